//! Processes: the real binaries over real iceoryx2 shared memory, on the real clock. Every test
//! here that starts processes holds [`quadfdi_tests::machine::turn`], so one realtime run at a
//! time has the machine's two cores and no other run creates shared-memory segments while a
//! test counts them; the tests that only read files or fly in-process run beside them.
//! One test binary for all of them (README "Tests" says why).

mod companion;
mod deploy;
mod foxglove;
mod ground;
mod hostile;
mod mcap;
mod pipeline;
mod python;
mod readme;
mod reliability;
mod replay;
mod shards;
mod shutdown;
