//! An iceoryx2 service variant whose wake-up event is a POSIX semaphore in shared memory
//! (`sem_post` / `sem_timedwait`, a futex on Linux) instead of the default Unix datagram socket.
//!
//! iceoryx2 builds a service type from its lower layer's concepts (`iceoryx2_cal`): storage,
//! shared memory, connection, and the event. Its `ipc::Service` takes
//! `UnixDatagramShmCountingBitSet` as the event; `iceoryx2_cal` also implements the same event
//! over an unnamed process-shared semaphore (`SemaphoreShmCountingBitSet`). [`Service`] is
//! `ipc::Service` with that one type changed; everything else — the publish-subscribe data path,
//! the naming, the dead-node clean-up — is iceoryx2's. `monitor-proc bench-transport` measures it
//! against the default (README, "Performance"); the pipeline keeps the default, see there why.
//!
//! Processes must agree on the variant: a service created by one variant is opened by another
//! as a different service (the event's storage differs).

use core::fmt::Debug;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::*;

/// `ipc::Service` with a shared-memory semaphore as its event.
#[derive(Debug, Clone)]
pub struct Service {}

impl iceoryx2::service::Service for Service {
    type StaticStorage = static_storage::recommended::Ipc;
    type ConfigSerializer = serialize::recommended::Recommended;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::PersistentIpc<T>;
    type Bag = bag::recommended::Recommended;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<T>;
    type ServiceNameHasher = hash::recommended::Recommended;
    type SharedMemory = shared_memory::recommended::Ipc<PoolAllocator>;
    type ResizableSharedMemory = resizable_shared_memory::recommended::Ipc<PoolAllocator>;
    type Connection = zero_copy_connection::recommended::Ipc;
    /// The one change: a semaphore in shared memory instead of a Unix datagram socket.
    type Event = event::implementations::SemaphoreShmCountingBitSet;
    type Monitoring = monitoring::recommended::Ipc;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
        arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl iceoryx2::service::internal::ServiceInternal<Service> for Service {}
