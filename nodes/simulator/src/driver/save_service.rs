//! The `~/save_state` service (`granular_msgs/srv/SaveState`): saves the
//! run's full state on request, as the `save_state` parameter does at a set
//! time. Requests are served between control periods (and while lockstep
//! waits for a command), so the saved state is one the run passes through:
//! `resume_file` continues from it bit for bit.

use super::dem::Simulation;
use granular_msgs::srv::{SaveState, SaveStateRequest, SaveStateResponse};
use granular_ros::{Logger, RosNode};
use ros2_client::Server;
use std::path::Path;

type BoxError = Box<dyn std::error::Error>;

/// Service name, under the node (`/<ns>/simulator/save_state`).
pub const NAME: &str = "~/save_state";

pub struct SaveService {
    server: Server<SaveStateRequest, SaveStateResponse>,
    log: Logger,
}

impl SaveService {
    pub fn new(ros: &mut RosNode) -> Result<SaveService, BoxError> {
        Ok(SaveService {
            server: ros.server::<SaveState>(NAME)?,
            log: ros.log.clone(),
        })
    }

    /// Answers every pending request by saving `sim` at its current step.
    pub fn serve(&self, sim: &Simulation) {
        self.answer(|path| save(sim, path));
    }

    /// Answers every pending request with a refusal (e.g. during preparation,
    /// whose states are not meant to be resumed).
    pub fn refuse(&self, reason: &str, step: u64, time: f64) {
        self.answer(|_| SaveStateResponse {
            success: false,
            message: reason.to_string(),
            step,
            time,
            ..Default::default()
        });
    }

    fn answer(&self, respond: impl Fn(&str) -> SaveStateResponse) {
        loop {
            let (id, request) = match self.server.receive_request() {
                Ok(Some(r)) => r,
                Ok(None) => return,
                Err(e) => {
                    self.log.warn(format!("save_state: bad request: {e:?}"));
                    return;
                }
            };
            let response = respond(&request.path);
            if response.success {
                self.log.info(format!(
                    "save_state: state at t = {:.6} (step {}) saved to {}",
                    response.time, response.step, response.path
                ));
            } else {
                self.log.warn(format!(
                    "save_state refused at t = {:.6}: {}; the run goes on",
                    response.time, response.message
                ));
            }
            if let Err(e) = self.server.send_response(id, response) {
                self.log
                    .warn(format!("save_state: response not sent: {e:?}"));
            }
        }
    }
}

fn save(sim: &Simulation, path: &str) -> SaveStateResponse {
    let mut response = SaveStateResponse {
        step: sim.step_count(),
        time: sim.time(),
        ..Default::default()
    };
    if path.is_empty() {
        response.message = "path is empty".into();
        return response;
    }
    let absolute = match std::path::absolute(Path::new(path)) {
        Ok(p) => p,
        Err(e) => {
            response.message = format!("{path}: {e}");
            return response;
        }
    };
    match sim.save_state(&absolute) {
        Ok(()) => {
            response.success = true;
            response.path = absolute.display().to_string();
        }
        Err(e) => response.message = format!("{}: {e}", absolute.display()),
    }
    response
}
