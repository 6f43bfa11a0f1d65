//! The five services of a run: the coordinator creates them, sized for its worker
//! count; workers open them as they are, asking for no sizes of their own.

use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::prelude::{ServiceName, ipc};
use iceoryx2::service::port_factory::{event, publish_subscribe};

use crate::error::FarmError;
use crate::protocol::{
    REQUESTS, RESULTS, RequestHeader, ResultHeader, TASK, TaskHeader, WAKE_COORDINATOR,
    WAKE_WORKERS,
};

/// Requests a worker's subscriber can hold unread (a batch and its recoveries).
const REQUEST_BUFFER: usize = 8;

/// The task, request and result services and the two wake-up event services.
#[derive(Debug)]
pub(crate) struct Services {
    pub task: publish_subscribe::PortFactory<ipc::Service, [u8], TaskHeader>,
    pub requests: publish_subscribe::PortFactory<ipc::Service, [f64], RequestHeader>,
    pub results: publish_subscribe::PortFactory<ipc::Service, [f64], ResultHeader>,
    pub wake_workers: event::PortFactory<ipc::Service>,
    pub wake_coordinator: event::PortFactory<ipc::Service>,
}

/// Results the coordinator's subscriber can hold unread: every worker's payoffs and
/// heartbeats of a few ticks.
fn result_buffer(capacity: usize) -> usize {
    4 * capacity + 8
}

fn service_name(name: &str) -> Result<ServiceName, FarmError> {
    ServiceName::new(name).map_err(|e| FarmError::ipc(format!("name the service {name}"), e))
}

/// Creates a service when `capacity` is given (the coordinator), opens it otherwise.
macro_rules! create_or_open {
    ($builder:expr, $capacity:expr, $name:expr, |$b:ident, $c:ident| $sized:expr) => {
        match $capacity {
            Some($c) => {
                let $b = $builder;
                $sized
                    .create()
                    .map_err(|e| FarmError::ipc(format!("create {}", $name), e))
            }
            None => $builder
                .open()
                .map_err(|e| FarmError::ipc(format!("open {}", $name), e)),
        }
    };
}

impl Services {
    /// Creates (`Some(capacity)`: the coordinator, for at most `capacity` worker nodes
    /// at a time, dead ones not yet cleaned up included) or opens (`None`: a worker)
    /// the services of a run.
    pub fn new(node: &Node<ipc::Service>, capacity: Option<usize>) -> Result<Services, FarmError> {
        let task = create_or_open!(
            node.service_builder(&service_name(TASK)?)
                .publish_subscribe::<[u8]>()
                .user_header::<TaskHeader>(),
            capacity,
            TASK,
            |b, c| b
                .enable_safe_overflow(true)
                .history_size(0)
                .subscriber_max_buffer_size(1)
                .max_publishers(1)
                .max_subscribers(c)
                .max_nodes(c + 1)
        )?;
        let requests = create_or_open!(
            node.service_builder(&service_name(REQUESTS)?)
                .publish_subscribe::<[f64]>()
                .user_header::<RequestHeader>(),
            capacity,
            REQUESTS,
            |b, c| b
                .enable_safe_overflow(false)
                .history_size(0)
                .subscriber_max_buffer_size(REQUEST_BUFFER)
                .max_publishers(1)
                .max_subscribers(c)
                .max_nodes(c + 1)
        )?;
        let results = create_or_open!(
            node.service_builder(&service_name(RESULTS)?)
                .publish_subscribe::<[f64]>()
                .user_header::<ResultHeader>(),
            capacity,
            RESULTS,
            |b, c| b
                .enable_safe_overflow(false)
                .history_size(0)
                .subscriber_max_buffer_size(result_buffer(c))
                .max_publishers(c)
                .max_subscribers(1)
                .max_nodes(c + 1)
        )?;
        let event = |name: &str, many_notifiers: bool| {
            create_or_open!(
                node.service_builder(&service_name(name)?).event(),
                capacity,
                name,
                |b, c| {
                    let (notifiers, listeners) = if many_notifiers { (c, 1) } else { (1, c) };
                    b.max_notifiers(notifiers)
                        .max_listeners(listeners)
                        .max_nodes(c + 1)
                }
            )
        };
        Ok(Services {
            task,
            requests,
            results,
            wake_workers: event(WAKE_WORKERS, false)?,
            wake_coordinator: event(WAKE_COORDINATOR, true)?,
        })
    }
}

/// One wait for the peer: polls `arrived` in a busy loop for up to `spin`, then, if
/// nothing came, blocks on `listener` (woken by the peer's notification) for at most
/// `tick`. Returns whether something arrived during the spin. A blocking wake-up costs
/// ~100 µs on an idle VM; the spin catches answers that come back sooner without
/// paying it, and the tick bounds how long a caller goes without checking its peers.
pub(crate) fn spin_then_block(
    listener: &Listener<ipc::Service>,
    spin: Duration,
    tick: Duration,
    mut arrived: impl FnMut() -> bool,
) -> Result<bool, FarmError> {
    let spin_until = Instant::now() + spin;
    loop {
        if arrived() {
            return Ok(true);
        }
        if Instant::now() >= spin_until {
            break;
        }
        // Yield rather than pause: with more processes than cores (coordinator and
        // workers on 2 vCPUs), a spinner must not keep a core from the one it waits for.
        std::thread::yield_now();
    }
    match listener.timed_wait(|_| {}, tick) {
        // A signal (Ctrl-Z then fg, a stop request) cut the wait short: a wake-up
        // like any other, after which the caller looks at its peers and its stop flag.
        Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(false),
        Err(e) => Err(FarmError::ipc("wait for a notification", e)),
    }
}
