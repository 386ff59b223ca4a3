#!/usr/bin/env python3
"""Fan a quadfdi Monte-Carlo study out on a Ray cluster, one shard per task, then merge.

    # on a cluster (after `ray start` on the nodes; monitor-proc built on every node):
    python3 examples/ray/montecarlo_ray.py --address auto --shards 64 \\
        --monitor target/release/monitor-proc --out runs/mc-ray -- --hours 10 --seed 7 --effects

    # on this machine, a local Ray instance with two workers:
    python3 examples/ray/montecarlo_ray.py --workers 2 --shards 4 --out runs/mc-ray -- --flights 40

Every shard runs `monitor-proc montecarlo ARGS --shard I/N --threads T --out OUT/shards/I` as a
Ray task (a subprocess of a Ray worker, so the flights run at native speed); then
`monitor-proc merge` writes OUT/summary.txt, summary.json, summary.html and flights.json — the
same summary one machine gives for the same master seed, but for the wall-time line. A shard
whose flights are not all as they should be exits 1 and is still a complete shard; any other
exit fails the study.

The same without Ray, as a Slurm array job (one shard per task):

    sbatch --array=0-63 --cpus-per-task=4 --wrap \\
      'monitor-proc montecarlo --hours 10 --seed 7 --shard $SLURM_ARRAY_TASK_ID/64 --out runs/mc/shards/$SLURM_ARRAY_TASK_ID'
    monitor-proc merge runs/mc/shards/* --out runs/mc
"""

import argparse
import os
import subprocess
import sys

import ray

# Exit codes of `monitor-proc montecarlo`: 0 every flight passed, 1 some did not (the shard's
# results are complete either way).
COMPLETE = (0, 1)


@ray.remote
def fly_shard(monitor: str, args: list, index: int, shards: int, threads: int, out: str):
    """One shard of the study; returns (index, exit code, output folder, the tail of stderr)."""
    cmd = [monitor, "montecarlo", *args, "--shard", f"{index}/{shards}",
           "--threads", str(threads), "--out", out]
    p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    return index, p.returncode, out, p.stderr[-2000:]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--address", help="Ray cluster address (e.g. auto); default: start a local instance")
    p.add_argument("--workers", type=int, default=os.cpu_count(),
                   help="CPUs of the local instance (without --address)")
    p.add_argument("--shards", type=int, required=True, help="shards to split the study into")
    p.add_argument("--threads", type=int, default=1, help="threads per shard (and CPUs per task)")
    p.add_argument("--monitor", default="target/release/monitor-proc", help="monitor-proc binary")
    p.add_argument("--out", required=True, help="output folder (shards under OUT/shards/)")
    p.add_argument("montecarlo_args", nargs=argparse.REMAINDER,
                   help="after --: the arguments of `monitor-proc montecarlo` (seed, flights or hours, ...)")
    a = p.parse_args()
    args = [x for x in a.montecarlo_args if x != "--"]
    monitor = os.path.abspath(a.monitor)
    if a.address:
        ray.init(address=a.address)
    else:
        ray.init(num_cpus=a.workers, include_dashboard=False, log_to_driver=False)
    task = fly_shard.options(num_cpus=a.threads)
    folders = [os.path.abspath(os.path.join(a.out, "shards", str(i))) for i in range(a.shards)]
    pending = [task.remote(monitor, args, i, a.shards, a.threads, folders[i]) for i in range(a.shards)]
    failed = []
    while pending:
        done, pending = ray.wait(pending)
        for index, code, out, err in ray.get(done):
            print(f"shard {index}/{a.shards}: exit {code} ({out})", flush=True)
            if code not in COMPLETE:
                failed.append(f"shard {index} exited {code}: {err}")
    ray.shutdown()
    if failed:
        print("\n".join(failed), file=sys.stderr)
        return 2
    merge = subprocess.run([monitor, "merge", *folders, "--out", a.out])
    return merge.returncode


if __name__ == "__main__":
    sys.exit(main())
