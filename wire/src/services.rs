//! Service names, QoS, and the helpers that open every service the same way
//! in every process. Nothing outside this file spells a service name or a
//! QoS number.
//!
//! Each publish-subscribe service has a paired event service of the same name:
//! iceoryx2 pub/sub has no wake-up of its own, so the sender notifies after
//! sending and the receiver blocks in a `WaitSet` on the listener (no busy loop:
//! five processes share two cores).

use crate::correction::{Correction, CorrectionHeader};
use crate::plot::{Plot, PlotBatchHeader, PlotsReady};
use crate::radar::{RadarId, MAX_RADARS};
use crate::target::{Target, TargetHeader, TargetsReady};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Plots, slices of [`Plot`] under a [`PlotBatchHeader`]: one service per radar,
/// `boresight/plots/<radar id>`, each with exactly one publisher, all sharing the
/// wake-up event service of this name. One service per radar isolates the radars
/// from each other, and keeps a subscriber's connection to a running radar
/// untouched when another radar's publisher joins (with several publishers on one
/// service, iceoryx2 0.10 was seen to lose queued samples of a running publisher
/// while another one connected: 176 of 34,856 plots in one of six runs here).
pub const PLOTS_SERVICE: &str = "boresight/plots";

/// The plots service of one radar.
pub fn plots_service_name(radar_id: RadarId) -> String {
    format!("{PLOTS_SERVICE}/{radar_id}")
}
/// The calibrator's correction table, slices of [`Correction`] under a [`CorrectionHeader`].
pub const CORRECTIONS_SERVICE: &str = "boresight/corrections";
/// The integrator's track updates, slices of [`Target`] under a [`TargetHeader`].
pub const TARGETS_SERVICE: &str = "boresight/targets";
/// The target consumers' answers to the integrator's handshake ([`TargetsReady`]).
pub const TARGETS_READY_SERVICE: &str = "boresight/targets/ready";

/// QoS of the services. A service is created by whichever process comes first
/// with these values; openers require at least them.
pub mod qos {
    use super::MAX_RADARS;
    /// Exactly one publisher per radar service: a second `publisher --radar N` on one
    /// prefix is refused by iceoryx2 itself ([`ServiceError::SecondWriter`]), so two
    /// writers can never interleave one radar's sequence numbers.
    pub const PLOTS_MAX_PUBLISHERS: usize = 1;
    /// Calibrator, integrator, and room for tools (recorders, benchmarks).
    pub const MAX_SUBSCRIBERS: usize = 8;
    /// Processes that may hold a service open at once.
    pub const MAX_NODES: usize = MAX_RADARS + 12;
    /// Batches a plot subscriber can hold before the publisher waits (back-pressure).
    pub const PLOTS_SUBSCRIBER_BUFFER: usize = 512;
    /// Samples a publisher may loan at once (in flight, not yet sent).
    pub const PLOTS_MAX_LOANED: usize = 4;
    /// First slice size a plot publisher allocates; slices grow by powers of two.
    pub const PLOTS_INITIAL_SLICE_LEN: usize = 64;
    /// Correction tables: late joiners get the current table at once.
    pub const CORRECTIONS_HISTORY: usize = 1;
    pub const CORRECTIONS_SUBSCRIBER_BUFFER: usize = 16;
    /// Target batches a subscriber can hold before the integrator waits.
    pub const TARGETS_SUBSCRIBER_BUFFER: usize = 512;
    pub const TARGETS_INITIAL_SLICE_LEN: usize = 64;
    pub const TARGETS_MAX_PUBLISHERS: usize = 2;
    /// A subscriber whose full queue has not moved for this long is taken for dead or hung.
    pub const STALLED_RECEIVER_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(2);
    /// How long the last batch of a stream waits for a full subscriber.
    pub const END_OF_STREAM_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(60);
    /// Exactly one calibrator per prefix: a second one is refused, so two correction
    /// tables can never compete.
    pub const CORRECTIONS_MAX_PUBLISHERS: usize = 1;
}

/// Errors of opening services or ports, with the iceoryx2 cause as text.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    #[error("invalid iceoryx2 prefix {0:?} (letters, digits, '_' or '-', at most 32 bytes)")]
    BadPrefix(String),
    #[error("cannot create iceoryx2 node {name}: {cause}")]
    Node { name: String, cause: String },
    #[error("cannot open service {service}: {cause}")]
    Service {
        service: &'static str,
        cause: String,
    },
    /// A service that must have one writer has one already (a second publisher of one
    /// radar, a second calibrator on one prefix).
    #[error("{what} is already running under this prefix (its service {service} allows one writer); stop it first, or use another --prefix")]
    SecondWriter { what: String, service: &'static str },
    #[error("cannot create a port on {service}: {cause}")]
    Port {
        service: &'static str,
        cause: String,
    },
    /// The shared-memory file system cannot hold a process's services: iceoryx2 would map
    /// segments it cannot back, and the first write to them would kill the process (SIGBUS).
    #[error("{path} has {free_kib} KiB free; a boresight process needs at least {need_kib} KiB of shared memory there (enlarge it, e.g. `mount -o remount,size=256M {path}`, or docker run --shm-size=256m)")]
    SharedMemoryTooSmall {
        path: &'static str,
        free_kib: u64,
        need_kib: u64,
    },
    /// The shared-memory file system is missing or not writable for this user.
    #[error("{path} is not usable for shared memory by this user: {cause}")]
    SharedMemoryUnusable { path: &'static str, cause: String },
}

/// Where iceoryx2 keeps its segments (POSIX shared memory on Linux).
pub const SHM_PATH: &str = "/dev/shm";

/// Free space a process needs in [`SHM_PATH`] before it opens its services: a publisher's
/// data segment holds [`qos::PLOTS_SUBSCRIBER_BUFFER`] batches for each of
/// [`qos::MAX_SUBSCRIBERS`], plus the management segments of every service. Measured: a
/// three-radar demo holds ~6 MiB of segments in all (`du -sk /dev/shm` mid-run); a
/// process needs one eighth of that, the sum of all with margin is this.
pub const MIN_SHM_FREE_BYTES: u64 = 16 << 20;

/// Checks that [`SHM_PATH`] is writable by this user and has at least `need_bytes` free
/// (statvfs), before any segment is created: a full or tiny /dev/shm is one clear error, not
/// a SIGBUS mid-run.
pub fn check_shared_memory(need_bytes: u64) -> Result<(), ServiceError> {
    let path = std::ffi::CString::new(SHM_PATH).unwrap_or_default();
    // SAFETY: access(2) and statvfs(3) on a NUL-terminated path, into a zeroed struct.
    let writable = unsafe { libc::access(path.as_ptr(), libc::W_OK | libc::X_OK) } == 0;
    if !writable {
        return Err(ServiceError::SharedMemoryUnusable {
            path: SHM_PATH,
            cause: std::io::Error::last_os_error().to_string(),
        });
    }
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    if unsafe { libc::statvfs(path.as_ptr(), &mut st) } != 0 {
        return Err(ServiceError::SharedMemoryUnusable {
            path: SHM_PATH,
            cause: std::io::Error::last_os_error().to_string(),
        });
    }
    #[allow(clippy::unnecessary_cast)] // the field types differ between platforms
    let free = (st.f_bavail as u64).saturating_mul(st.f_frsize as u64);
    if free < need_bytes {
        return Err(ServiceError::SharedMemoryTooSmall {
            path: SHM_PATH,
            free_kib: free / 1024,
            need_kib: need_bytes / 1024,
        });
    }
    Ok(())
}

pub type TargetsReadyService = publish_subscribe::PortFactory<ipc::Service, TargetsReady, ()>;
pub type ReadyService = publish_subscribe::PortFactory<ipc::Service, PlotsReady, ()>;
pub type ReadyPublisher = Publisher<ipc::Service, PlotsReady, ()>;
pub type ReadySubscriber = Subscriber<ipc::Service, PlotsReady, ()>;
pub type PlotService = publish_subscribe::PortFactory<ipc::Service, [Plot], PlotBatchHeader>;
pub type PlotPublisher = Publisher<ipc::Service, [Plot], PlotBatchHeader>;
pub type PlotSubscriber = Subscriber<ipc::Service, [Plot], PlotBatchHeader>;
pub type CorrectionPublisher = Publisher<ipc::Service, [Correction], CorrectionHeader>;
pub type CorrectionSubscriber = Subscriber<ipc::Service, [Correction], CorrectionHeader>;
pub type TargetPublisher = Publisher<ipc::Service, [Target], TargetHeader>;
pub type TargetSubscriber = Subscriber<ipc::Service, [Target], TargetHeader>;
pub type TargetsReadyPublisher = Publisher<ipc::Service, TargetsReady, ()>;
pub type TargetsReadySubscriber = Subscriber<ipc::Service, TargetsReady, ()>;
pub type Notifier = iceoryx2::port::notifier::Notifier<ipc::Service>;
pub type Listener = iceoryx2::port::listener::Listener<ipc::Service>;

/// A process's iceoryx2 node and the boresight services, opened the same way
/// everywhere. Every process of one deployment uses the same `prefix`, so
/// several deployments (or tests) on one host never see each other.
pub struct Services {
    pub node: Node<ipc::Service>,
    pub plots_event: event::PortFactory<ipc::Service>,
    pub corrections: publish_subscribe::PortFactory<ipc::Service, [Correction], CorrectionHeader>,
    pub corrections_event: event::PortFactory<ipc::Service>,
    pub targets: publish_subscribe::PortFactory<ipc::Service, [Target], TargetHeader>,
    pub targets_event: event::PortFactory<ipc::Service>,
}

/// The iceoryx2 configuration of a deployment: the global config with our prefix.
pub fn config_with_prefix(prefix: &str) -> Result<Config, ServiceError> {
    let ok = !prefix.is_empty()
        && prefix.len() <= 32
        && prefix
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if !ok {
        return Err(ServiceError::BadPrefix(prefix.to_string()));
    }
    let mut cfg = Config::global_config().clone();
    cfg.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(|_| ServiceError::BadPrefix(prefix.to_string()))?;
    Ok(cfg)
}

/// iceoryx2 refuses a service whose payload type name differs from the opener's: with the
/// pinned, versioned type names (`boresight::Correction::v3`, `boresight::Plot::v3`) that is a
/// process built against another wire layout. Says so, instead of the bare variant name.
fn layout_hint(cause: String) -> String {
    if cause.contains("IncompatibleTypes") {
        format!(
            "{cause}: the service exists with another payload layout (a process built against \
             another wire layout version is running under this prefix; this one reads \
             Correction layout v{}, {})",
            crate::correction::CORRECTION_LAYOUT_VERSION,
            "boresight::Plot::v3"
        )
    } else {
        cause
    }
}

fn service_name(name: &'static str) -> Result<ServiceName, ServiceError> {
    ServiceName::new(name).map_err(|e| ServiceError::Service {
        service: name,
        cause: format!("{e:?}"),
    })
}

fn open_event(
    node: &Node<ipc::Service>,
    name: &'static str,
) -> Result<event::PortFactory<ipc::Service>, ServiceError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_nodes(qos::MAX_NODES)
        .max_notifiers(qos::MAX_NODES)
        .max_listeners(qos::MAX_NODES)
        .open_or_create()
        .map_err(|e| ServiceError::Service {
            service: name,
            cause: format!("{e:?}"),
        })
}

impl Services {
    /// Creates the node `node_name` under `prefix` and opens (or creates) all services.
    pub fn open(prefix: &str, node_name: &str) -> Result<Self, ServiceError> {
        let cfg = config_with_prefix(prefix)?;
        check_shared_memory(MIN_SHM_FREE_BYTES)?;
        let name = NodeName::new(node_name).map_err(|e| ServiceError::Node {
            name: node_name.to_string(),
            cause: format!("{e:?}"),
        })?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&cfg)
            // The roles end their loops on SIGINT/SIGTERM themselves (node.wait / WaitSet).
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc::Service>()
            .map_err(|e| ServiceError::Node {
                name: node_name.to_string(),
                cause: format!("{e:?}"),
            })?;
        // A crashed process of an earlier run may have left resources; reclaim them.
        let _ = node.try_cleanup_dead_nodes();

        let corrections = node
            .service_builder(&service_name(CORRECTIONS_SERVICE)?)
            .publish_subscribe::<[Correction]>()
            .user_header::<CorrectionHeader>()
            .max_publishers(qos::CORRECTIONS_MAX_PUBLISHERS)
            .max_subscribers(qos::MAX_SUBSCRIBERS + MAX_RADARS)
            .max_nodes(qos::MAX_NODES)
            .history_size(qos::CORRECTIONS_HISTORY)
            .subscriber_max_buffer_size(qos::CORRECTIONS_SUBSCRIBER_BUFFER)
            // Only the newest table matters: a slow reader may lose old tables.
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| ServiceError::Service {
                service: CORRECTIONS_SERVICE,
                cause: layout_hint(format!("{e:?}")),
            })?;
        let targets = node
            .service_builder(&service_name(TARGETS_SERVICE)?)
            .publish_subscribe::<[Target]>()
            .user_header::<TargetHeader>()
            .max_publishers(qos::TARGETS_MAX_PUBLISHERS)
            .max_subscribers(qos::MAX_SUBSCRIBERS)
            .max_nodes(qos::MAX_NODES)
            .history_size(0)
            .subscriber_max_buffer_size(qos::TARGETS_SUBSCRIBER_BUFFER)
            .enable_safe_overflow(false)
            .open_or_create()
            .map_err(|e| ServiceError::Service {
                service: TARGETS_SERVICE,
                cause: format!("{e:?}"),
            })?;
        Ok(Self {
            plots_event: open_event(&node, PLOTS_SERVICE)?,
            corrections_event: open_event(&node, CORRECTIONS_SERVICE)?,
            targets_event: open_event(&node, TARGETS_SERVICE)?,
            node,
            corrections,
            targets,
        })
    }

    /// Opens (or creates) the plots service of one radar.
    pub fn plots(&self, radar_id: RadarId) -> Result<PlotService, ServiceError> {
        let name = plots_service_name(radar_id);
        let service_name = ServiceName::new(&name).map_err(|e| ServiceError::Service {
            service: PLOTS_SERVICE,
            cause: format!("{name}: {e:?}"),
        })?;
        self.node
            .service_builder(&service_name)
            .publish_subscribe::<[Plot]>()
            .user_header::<PlotBatchHeader>()
            .max_publishers(qos::PLOTS_MAX_PUBLISHERS)
            .max_subscribers(qos::MAX_SUBSCRIBERS)
            .max_nodes(qos::MAX_NODES)
            .history_size(0)
            .subscriber_max_buffer_size(qos::PLOTS_SUBSCRIBER_BUFFER)
            // No overwriting: a full subscriber makes the publisher wait (zero loss).
            .enable_safe_overflow(false)
            .open_or_create()
            .map_err(|e| ServiceError::Service {
                service: PLOTS_SERVICE,
                cause: layout_hint(format!("{name}: {e:?}")),
            })
    }

    /// The consumers' "connected" answers to one radar's publisher ([`PlotsReady`]).
    pub fn plots_ready(&self, radar_id: RadarId) -> Result<ReadyService, ServiceError> {
        let name = format!("{}/ready", plots_service_name(radar_id));
        self.ready_service(&name, PLOTS_SERVICE)
    }

    /// A handshake's answer service (`PlotsReady`, `TargetsReady`): answers from every
    /// consumer, read by the one sender; only the newest answers matter.
    fn ready_service<T: std::fmt::Debug + ZeroCopySend + 'static>(
        &self,
        name: &str,
        service: &'static str,
    ) -> Result<publish_subscribe::PortFactory<ipc::Service, T, ()>, ServiceError> {
        let service_name = ServiceName::new(name).map_err(|e| ServiceError::Service {
            service,
            cause: format!("{name}: {e:?}"),
        })?;
        self.node
            .service_builder(&service_name)
            .publish_subscribe::<T>()
            .max_publishers(qos::MAX_SUBSCRIBERS + 2)
            .max_subscribers(2)
            .max_nodes(qos::MAX_NODES)
            .history_size(0)
            .subscriber_max_buffer_size(qos::MAX_SUBSCRIBERS * 4)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| ServiceError::Service {
                service,
                cause: format!("{name}: {e:?}"),
            })
    }

    /// A plot publisher that waits (never drops) when a subscriber is full, up to
    /// [`qos::STALLED_RECEIVER_TIMEOUT`]: a subscriber that takes nothing for that long is
    /// taken for dead or hung, and while it stays so (a discard less than a second ago) it
    /// receives only what fits into its queue (the rest is discarded for it alone and counted
    /// in `stalled_discards`), so one dead consumer cannot stop the pipeline. A subscriber
    /// that recovered is waited for again. While `end_of_stream` is set (the stream's last
    /// batch, without which a consumer never ends) the wait is up to
    /// [`qos::END_OF_STREAM_TIMEOUT`] and never cut short.
    pub fn plot_publisher(
        &self,
        plots: &PlotService,
        stalled_discards: Arc<AtomicU64>,
        end_of_stream: Arc<std::sync::atomic::AtomicBool>,
    ) -> Result<PlotPublisher, ServiceError> {
        let handler = backpressure_handler(stalled_discards, end_of_stream);
        plots
            .publisher_builder()
            .initial_max_slice_len(qos::PLOTS_INITIAL_SLICE_LEN)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .max_loaned_samples(qos::PLOTS_MAX_LOANED)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(handler)
            .create()
            .map_err(|e| match e {
                PublisherCreateError::ExceedsMaxSupportedPublishers => ServiceError::SecondWriter {
                    what: format!("a publisher of {}", plots.name().as_str()),
                    service: PLOTS_SERVICE,
                },
                e => ServiceError::Port {
                    service: PLOTS_SERVICE,
                    cause: format!("{e:?}"),
                },
            })
    }
    pub fn plot_subscriber(&self, plots: &PlotService) -> Result<PlotSubscriber, ServiceError> {
        plots
            .subscriber_builder()
            .buffer_size(qos::PLOTS_SUBSCRIBER_BUFFER)
            .create()
            .map_err(|e| ServiceError::Port {
                service: PLOTS_SERVICE,
                cause: format!("{e:?}"),
            })
    }
    pub fn correction_publisher(&self) -> Result<CorrectionPublisher, ServiceError> {
        self.corrections
            .publisher_builder()
            .initial_max_slice_len(MAX_RADARS)
            .create()
            .map_err(|e| match e {
                PublisherCreateError::ExceedsMaxSupportedPublishers => ServiceError::SecondWriter {
                    what: "a calibrator".into(),
                    service: CORRECTIONS_SERVICE,
                },
                e => ServiceError::Port {
                    service: CORRECTIONS_SERVICE,
                    cause: format!("{e:?}"),
                },
            })
    }
    pub fn correction_subscriber(&self) -> Result<CorrectionSubscriber, ServiceError> {
        self.corrections
            .subscriber_builder()
            .buffer_size(qos::CORRECTIONS_SUBSCRIBER_BUFFER)
            .create()
            .map_err(|e| ServiceError::Port {
                service: CORRECTIONS_SERVICE,
                cause: format!("{e:?}"),
            })
    }
    /// A target publisher with the plot publisher's back-pressure policy (waits, sleeping,
    /// for a full consumer; a consumer that takes nothing for
    /// [`qos::STALLED_RECEIVER_TIMEOUT`] is taken for dead and counted in `stalled_discards`;
    /// the end of stream waits up to [`qos::END_OF_STREAM_TIMEOUT`]).
    pub fn target_publisher(
        &self,
        stalled_discards: Arc<AtomicU64>,
        end_of_stream: Arc<std::sync::atomic::AtomicBool>,
    ) -> Result<TargetPublisher, ServiceError> {
        self.targets
            .publisher_builder()
            .initial_max_slice_len(qos::TARGETS_INITIAL_SLICE_LEN)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .max_loaned_samples(qos::PLOTS_MAX_LOANED)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(backpressure_handler(stalled_discards, end_of_stream))
            .create()
            .map_err(|e| ServiceError::Port {
                service: TARGETS_SERVICE,
                cause: format!("{e:?}"),
            })
    }
    /// A consumer of the fused targets that answers the integrator's handshake
    /// ([`TargetsReady`]). Create it before the integrator starts, or the first updates are
    /// not seen (the targets service keeps no history).
    pub fn target_receiver(&self) -> Result<TargetReceiver, ServiceError> {
        let subscriber = self
            .targets
            .subscriber_builder()
            .buffer_size(qos::TARGETS_SUBSCRIBER_BUFFER)
            .create()
            .map_err(|e| ServiceError::Port {
                service: TARGETS_SERVICE,
                cause: format!("{e:?}"),
            })?;
        let ready = self
            .targets_ready()?
            .publisher_builder()
            .create()
            .map_err(|e| ServiceError::Port {
                service: TARGETS_SERVICE,
                cause: format!("ready: {e:?}"),
            })?;
        let consumer_id = new_consumer_id();
        Ok(TargetReceiver {
            subscriber,
            ready,
            consumer_id,
            answered: false,
        })
    }

    /// The target consumers' "connected" answers to the integrator ([`TargetsReady`]).
    pub fn targets_ready(&self) -> Result<TargetsReadyService, ServiceError> {
        self.ready_service(TARGETS_READY_SERVICE, TARGETS_READY_SERVICE)
    }
    pub fn notifier(
        &self,
        ev: &event::PortFactory<ipc::Service>,
        service: &'static str,
    ) -> Result<Notifier, ServiceError> {
        ev.notifier_builder()
            .create()
            .map_err(|e| ServiceError::Port {
                service,
                cause: format!("{e:?}"),
            })
    }
    pub fn listener(
        &self,
        ev: &event::PortFactory<ipc::Service>,
        service: &'static str,
    ) -> Result<Listener, ServiceError> {
        ev.listener_builder()
            .create()
            .map_err(|e| ServiceError::Port {
                service,
                cause: format!("{e:?}"),
            })
    }
}

/// How [`await_consumers`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handshake {
    /// The wanted number of distinct consumers answered.
    Complete,
    /// SIGINT/SIGTERM came first.
    Terminated,
    /// The timeout passed with `answered` consumers.
    TimedOut {
        answered: usize,
        waited: std::time::Duration,
    },
}

/// The sending side of a readiness handshake ([`PlotsReady`], [`TargetsReady`]): `hello`
/// (an empty batch) at once and every 50 ms, since the service keeps no history and a
/// consumer that subscribes later needs a new one; `poll` adds the ids of the consumers
/// that answered; done when `want` distinct ones did. Between polls it waits 2 ms on the
/// node, which a termination signal ends. `want == 0` is complete at once.
pub fn await_consumers<E>(
    node: &Node<ipc::Service>,
    want: usize,
    timeout: std::time::Duration,
    mut hello: impl FnMut() -> Result<(), E>,
    mut poll: impl FnMut(&mut std::collections::BTreeSet<u64>),
) -> Result<Handshake, E> {
    let mut answered = std::collections::BTreeSet::new();
    let start = std::time::Instant::now();
    let mut last_hello: Option<std::time::Instant> = None;
    while answered.len() < want {
        if last_hello.is_none_or(|t| t.elapsed() > std::time::Duration::from_millis(50)) {
            hello()?;
            last_hello = Some(std::time::Instant::now());
        }
        poll(&mut answered);
        if answered.len() >= want {
            break;
        }
        if start.elapsed() > timeout {
            return Ok(Handshake::TimedOut {
                answered: answered.len(),
                waited: start.elapsed(),
            });
        }
        if crate::signals::pause(node, std::time::Duration::from_millis(2)) {
            return Ok(Handshake::Terminated);
        }
    }
    Ok(Handshake::Complete)
}

/// A consumer's id in the handshakes: distinct per process and per port.
pub(crate) fn new_consumer_id() -> u64 {
    (u64::from(std::process::id()) << 32) ^ crate::time::monotonic_ns()
}

/// Retries of a full queue that are left to iceoryx2's own wait (a `sched_yield` each)
/// before the handler sleeps between retries.
const BACKPRESSURE_YIELDS: u64 = 16;
/// Sleep between later retries of a full queue.
const BACKPRESSURE_SLEEP: std::time::Duration = std::time::Duration::from_micros(50);

/// The back-pressure policy of every publisher whose consumers must not lose data (plots,
/// targets): retry a full consumer queue; a consumer that takes nothing for
/// [`qos::STALLED_RECEIVER_TIMEOUT`] is taken for dead or hung, and while it stays so (a
/// discard less than a second ago) it receives only what fits into its queue (the rest is
/// discarded for it alone and counted), so one dead consumer cannot stop the pipeline. While
/// `end_of_stream` is set the wait is up to [`qos::END_OF_STREAM_TIMEOUT`] and never cut short.
///
/// Why it sleeps: iceoryx2 0.10 retries a full queue with 10,000 `sched_yield`s before its
/// first sleep. On two cores that spin takes the CPU from the very consumer it waits for:
/// in a saturating run the publisher and integrator burned 100+ µs of CPU per plot that way.
/// After [`BACKPRESSURE_YIELDS`] retries the handler sleeps [`BACKPRESSURE_SLEEP`] per retry.
fn backpressure_handler(
    stalled_discards: Arc<AtomicU64>,
    end_of_stream: Arc<std::sync::atomic::AtomicBool>,
) -> impl Fn(&iceoryx2::port::BackpressureInfo) -> iceoryx2::port::BackpressureAction
       + Send
       + Sync
       + 'static {
    let stalled: Mutex<std::collections::HashMap<u128, std::time::Instant>> =
        Mutex::new(Default::default());
    move |info: &iceoryx2::port::BackpressureInfo| {
        let last = end_of_stream.load(Ordering::Relaxed);
        let limit = if last {
            qos::END_OF_STREAM_TIMEOUT
        } else {
            qos::STALLED_RECEIVER_TIMEOUT
        };
        {
            let mut stalled = stalled.lock().unwrap_or_else(|e| e.into_inner());
            let still_stalled = !last
                && stalled
                    .get(&info.receiver_port_id)
                    .is_some_and(|t| t.elapsed() < std::time::Duration::from_secs(1));
            if still_stalled || info.elapsed_time > limit {
                stalled.insert(info.receiver_port_id, std::time::Instant::now());
                stalled_discards.fetch_add(1, Ordering::Relaxed);
                return iceoryx2::port::BackpressureAction::DiscardData;
            }
        }
        if info.retries >= BACKPRESSURE_YIELDS {
            std::thread::sleep(BACKPRESSURE_SLEEP);
        }
        iceoryx2::port::BackpressureAction::Retry
    }
}

/// Connects correction subscribers that joined since the last send and hands them the
/// current table (iceoryx2 delivers history only when the publisher updates its
/// connections, which `send` does implicitly). The calibrator calls this periodically, so
/// a late joiner gets the current corrections at once, not only at the next publication.
pub fn serve_late_joiners(publisher: &CorrectionPublisher) -> Result<(), ServiceError> {
    use iceoryx2::port::update_connections::UpdateConnections;
    publisher
        .update_connections()
        .map_err(|e| ServiceError::Port {
            service: CORRECTIONS_SERVICE,
            cause: format!("update connections: {e:?}"),
        })
}

/// A target subscriber that answers the integrator's handshake: on the first slice it
/// receives (which proves its connection), it sends one [`TargetsReady`]. Use it in place
/// of a bare subscriber everywhere targets are consumed.
pub struct TargetReceiver {
    subscriber: TargetSubscriber,
    ready: TargetsReadyPublisher,
    consumer_id: u64,
    answered: bool,
}

pub type TargetSample = iceoryx2::sample::Sample<ipc::Service, [Target], TargetHeader>;

impl TargetReceiver {
    /// The next target slice, if any (answering the handshake on the first one).
    pub fn receive(&mut self) -> Result<Option<TargetSample>, ServiceError> {
        let sample = self.subscriber.receive().map_err(|e| ServiceError::Port {
            service: TARGETS_SERVICE,
            cause: format!("receive: {e:?}"),
        })?;
        if sample.is_some() && !self.answered {
            let answer = TargetsReady {
                consumer_id: self.consumer_id,
            };
            self.answered = match self.ready.loan_uninit() {
                Ok(s) => s.write_payload(answer).send().is_ok(),
                Err(_) => false,
            };
        }
        Ok(sample)
    }

    /// True once this receiver answered the handshake.
    pub fn answered(&self) -> bool {
        self.answered
    }
}
