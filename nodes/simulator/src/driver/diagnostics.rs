//! /diagnostics (diagnostic_msgs/DiagnosticArray) for the wall commands:
//! counts received, accepted and rejected per reason, published by a thread
//! of its own every `period` and at once when a command is rejected, so
//! that a monitor sees a rejection even while the simulator waits in lockstep.

use super::commands::{Reason, Tally};
use granular_msgs::builtin_interfaces::Time;
use granular_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use granular_msgs::std_msgs::Header;
use ros2_client::Publisher;
use std::sync::mpsc::{self, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// The status of the wall commands as a DiagnosticStatus: OK while every
/// command was accepted, WARN once one was rejected (the counts stay).
pub fn status(t: &Tally, name: &str, hardware_id: &str) -> DiagnosticStatus {
    let rejected = t.rejected_total();
    let kv = |key: String, value: String| KeyValue { key, value };
    let mut values = vec![
        kv("received".into(), t.received.to_string()),
        kv("accepted".into(), t.accepted.to_string()),
        kv("rejected".into(), rejected.to_string()),
    ];
    for r in Reason::ALL {
        values.push(kv(
            format!("rejected.{}", r.key()),
            t.rejected[r as usize].to_string(),
        ));
    }
    values.push(kv(
        "last_rejection".into(),
        t.last_rejection.clone().unwrap_or_default(),
    ));
    DiagnosticStatus {
        level: if rejected == 0 {
            DiagnosticStatus::OK
        } else {
            DiagnosticStatus::WARN
        },
        name: format!("{name}: wall commands"),
        message: if rejected == 0 {
            format!("all {} commands accepted", t.received)
        } else {
            format!("{rejected} of {} commands rejected", t.received)
        },
        hardware_id: hardware_id.to_string(),
        values,
    }
}

/// The publishing thread and what feeds it.
pub struct Diagnostics {
    pub tally: Arc<Mutex<Tally>>,
    changed: Option<Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl Diagnostics {
    pub fn start(
        publisher: Publisher<DiagnosticArray>,
        name: String,
        hardware_id: String,
        period: Duration,
    ) -> std::io::Result<Diagnostics> {
        let tally = Arc::new(Mutex::new(Tally::default()));
        let (tx, rx) = mpsc::channel::<()>();
        let shared = tally.clone();
        let thread = std::thread::Builder::new()
            .name("diagnostics".into())
            .spawn(move || loop {
                let last = matches!(rx.recv_timeout(period), Err(RecvTimeoutError::Disconnected));
                let t = shared.lock().expect("tally lock").clone();
                publisher
                    .publish(DiagnosticArray {
                        header: Header {
                            stamp: Time::now(),
                            frame_id: String::new(),
                        },
                        status: vec![status(&t, &name, &hardware_id)],
                    })
                    .ok();
                if last {
                    return;
                }
            })?;
        Ok(Diagnostics {
            tally,
            changed: Some(tx),
            thread: Some(thread),
        })
    }

    /// Publishes now (a command was rejected).
    pub fn changed(&self) {
        if let Some(tx) = &self.changed {
            tx.send(()).ok();
        }
    }

    /// Publishes the final counts and ends the thread.
    pub fn finish(&mut self) {
        self.changed.take();
        if let Some(t) = self.thread.take() {
            t.join().ok();
        }
    }
}
