//! The four services of a run, built with the same settings on both sides: the
//! coordinator creates them, workers open them.

use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::{ServiceName, ipc};
use iceoryx2::service::port_factory::{event, publish_subscribe};

use crate::error::FarmError;
use crate::protocol::{
    REQUESTS, RESULTS, RequestHeader, ResultHeader, WAKE_COORDINATOR, WAKE_WORKERS,
};

/// Requests a worker's subscriber can hold unread (a batch and its recoveries).
const REQUEST_BUFFER: usize = 8;

/// The request and result services and the two wake-up event services.
#[derive(Debug)]
pub(crate) struct Services {
    pub requests: publish_subscribe::PortFactory<ipc::Service, [f64], RequestHeader>,
    pub results: publish_subscribe::PortFactory<ipc::Service, [f64], ResultHeader>,
    pub wake_workers: event::PortFactory<ipc::Service>,
    pub wake_coordinator: event::PortFactory<ipc::Service>,
}

/// Results the coordinator's subscriber can hold unread: every worker's payoffs and
/// heartbeats of a few ticks.
pub(crate) fn result_buffer(capacity: usize) -> usize {
    4 * capacity + 8
}

fn service_name(name: &str) -> Result<ServiceName, FarmError> {
    ServiceName::new(name).map_err(|e| FarmError::ipc(format!("name the service {name}"), e))
}

impl Services {
    /// Creates (coordinator) or opens (worker) the services of a run that holds at
    /// most `capacity` worker nodes at a time, dead ones not yet cleaned up included.
    pub fn new(
        node: &Node<ipc::Service>,
        capacity: usize,
        create: bool,
    ) -> Result<Services, FarmError> {
        let nodes = capacity + 1;
        let verb = if create { "create" } else { "open" };
        let requests = node
            .service_builder(&service_name(REQUESTS)?)
            .publish_subscribe::<[f64]>()
            .user_header::<RequestHeader>()
            .enable_safe_overflow(false)
            .history_size(0)
            .subscriber_max_buffer_size(REQUEST_BUFFER)
            .max_publishers(1)
            .max_subscribers(capacity)
            .max_nodes(nodes);
        let requests = if create {
            requests
                .create()
                .map_err(|e| FarmError::ipc(format!("{verb} {REQUESTS}"), e))?
        } else {
            requests
                .open()
                .map_err(|e| FarmError::ipc(format!("{verb} {REQUESTS}"), e))?
        };

        let results = node
            .service_builder(&service_name(RESULTS)?)
            .publish_subscribe::<[f64]>()
            .user_header::<ResultHeader>()
            .enable_safe_overflow(false)
            .history_size(0)
            .subscriber_max_buffer_size(result_buffer(capacity))
            .max_publishers(capacity)
            .max_subscribers(1)
            .max_nodes(nodes);
        let results = if create {
            results
                .create()
                .map_err(|e| FarmError::ipc(format!("{verb} {RESULTS}"), e))?
        } else {
            results
                .open()
                .map_err(|e| FarmError::ipc(format!("{verb} {RESULTS}"), e))?
        };

        let event = |name: &str, notifiers: usize, listeners: usize| {
            let builder = node
                .service_builder(&service_name(name)?)
                .event()
                .max_notifiers(notifiers)
                .max_listeners(listeners)
                .max_nodes(nodes);
            if create {
                builder
                    .create()
                    .map_err(|e| FarmError::ipc(format!("{verb} {name}"), e))
            } else {
                builder
                    .open()
                    .map_err(|e| FarmError::ipc(format!("{verb} {name}"), e))
            }
        };
        Ok(Services {
            requests,
            results,
            wake_workers: event(WAKE_WORKERS, 1, capacity)?,
            wake_coordinator: event(WAKE_COORDINATOR, capacity, 1)?,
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
    listener
        .timed_wait(|_| {}, tick)
        .map_err(|e| FarmError::ipc("wait for a notification", e))?;
    Ok(false)
}
