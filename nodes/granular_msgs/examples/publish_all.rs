//! End-to-end helper for tests/python/test_msgs_decode.py: a ros2-client node
//! that publishes one sample of every message type with known contents, plus
//! /clock and two large ParticleStates streams, so that a real rclpy can check
//! what it decodes.
//!
//! Usage:
//!   publish_all            publish (domain from ROS_DOMAIN_ID) until killed or
//!                          PUBLISH_ALL_SECONDS (default 120) have passed
//!   publish_all --schema   print the generated fields and constants as JSON
//!
//! Protocol (stdout, one JSON object per line):
//!   {"event":"sizes", ...}    serialized sizes in bytes, CDR header included
//!   {"event":"matched"}       every small topic has a subscriber; samples sent
//!   {"event":"timeout", ...}  no subscriber within 60 s (exit code 2)
//!
//! Topics (all under /test except /clock):
//!   /test/run (latched, published before anyone subscribes), /test/wall_command,
//!   /test/particles, /test/contacts, /test/walls, /test/observables,
//!   /test/alerts, /test/diagnostics: reliable, one sample each, after a match;
//!   /clock (rosgraph_msgs/Clock, reliable), /test/particles_1024 and
//!   /test/particles_16384 (2D, best-effort): at 10 Hz; `stamp` is the system
//!   time just before publish(), `step` counts up, time = 0.1 * step.

use std::io::Write;
use std::time::{Duration, Instant};

use granular_msgs::builtin_interfaces::Time;
use granular_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use granular_msgs::msg::*;
use granular_msgs::rosgraph_msgs::Clock;
use granular_msgs::{create_topic, qos, std_msgs, RosMessage};
use ros2_client::{NodeName, NodeOptions, Publisher};

type BoxError = Box<dyn std::error::Error>;

fn cdr_size<M: RosMessage>(m: &M) -> usize {
    // RustDDS puts a 4-byte encapsulation header in front of the CDR body.
    4 + cdr_encoding::to_vec::<M, byteorder::LittleEndian>(m)
        .expect("serialize")
        .len()
}

/// The large 2D sample. Values are formulas that the Python test repeats
/// with numpy (same IEEE operations, so exact equality holds).
pub fn large_particles(n: usize) -> ParticleStates {
    ParticleStates {
        dim: 2,
        n: n as u32,
        radius: (0..n).map(|k| 0.004 + (k % 7) as f64 * 1e-4).collect(),
        position: (0..2 * n).map(|i| i as f64 * 1e-4).collect(),
        velocity: (0..2 * n).map(|i| -(i as f64) * 1e-6).collect(),
        angular_velocity: (0..n).map(|k| k as f64 * 0.5).collect(),
        kinetic_energy: (0..n).map(|k| k as f64 * 1e-9).collect(),
        ..Default::default()
    }
}

fn run_description() -> RunDescription {
    RunDescription {
        stamp: Time::now(),
        config_yaml: "n: 16\ndim: 2\nseed: 42\nboundary: walls\n".into(),
        seed: 42,
        n: 16,
        dim: 2,
        boundary: "walls".into(),
        sync_mode: "lockstep".into(),
        dt: 1.25e-4,
        control_period: 0.01,
    }
}

fn wall_command() -> WallCommand {
    WallCommand {
        stamp: Time {
            sec: 100,
            nanosec: 200,
        },
        sequence: 7,
        valid_from: 2.5,
        wall: ["x_lo", "x_hi", "y_lo", "y_hi"].map(String::from).to_vec(),
        force: vec![0.8, 0.8, 1.6, 1.6],
        force_rate: vec![0.0, 0.0, 1.28e-3, 1.28e-3],
    }
}

fn particles_small() -> ParticleStates {
    ParticleStates {
        stamp: Time::now(),
        step: 11,
        time: 0.125,
        dim: 2,
        n: 3,
        radius: vec![0.05, 0.045, 0.04],
        position: vec![0.1, 0.11, 0.2, 0.21, 0.3, 0.31],
        velocity: vec![0.0, -1e-3, -2e-3, -3e-3, -4e-3, -5e-3],
        angular_velocity: vec![0.5, -0.25, 1e-9],
        kinetic_energy: vec![1e-6, 2e-6, 3e-6],
    }
}

fn contacts() -> Contacts {
    Contacts {
        stamp: Time::now(),
        step: 11,
        time: 0.125,
        dim: 2,
        i: vec![0, 0, 1, 2],
        j: vec![1, 2, Contacts::WALL_Y_LO, Contacts::WALL_X_HI],
        is_wall: vec![false, false, true, true],
        status: vec![
            Contacts::CLOSED,
            Contacts::SLIDING,
            Contacts::SLIDING,
            Contacts::SLIDING,
        ],
        normal: vec![1.0, 0.0, 0.6, 0.8, 0.0, 1.0, -1.0, 0.0],
        normal_force: vec![0.5, 0.25, 0.125, 0.0625],
        tangential_force: vec![0.0, 0.1, -0.05, 0.0375, 0.0, 0.0, 0.0, 0.0],
        overlap: vec![1e-4, 2e-4, 3e-4, 4e-4],
    }
}

fn walls() -> Walls {
    Walls {
        stamp: Time::now(),
        step: 11,
        time: 0.125,
        dim: 2,
        name: ["x_lo", "x_hi", "y_lo", "y_hi"].map(String::from).to_vec(),
        position: vec![0.05, 0.95, 0.04, 0.96],
        velocity: vec![1e-4, -1e-4, 2e-4, -2e-4],
        applied_force: vec![0.8, 0.8, 1.6, 1.6],
        contact_force: vec![0.79, 0.81, 1.59, 1.61],
        length: vec![0.9, 0.92],
        stress: vec![0.8 / 0.92, 1.6 / 0.9],
        deviatoric_stress: 1.6 / 0.9 - 0.8 / 0.92,
        deviatoric_strain: 0.0125,
        membrane_left: vec![3, 1],
        membrane_right: vec![2],
        membrane_anchor_x: 0.5,
        membrane_tension: 0.67,
    }
}

fn observables() -> Observables {
    Observables {
        stamp: Time::now(),
        step: 11,
        time: 0.125,
        f_over_f0: 2.0,
        kinetic_energy_translational: 1e-5,
        kinetic_energy_rotational: 2e-6,
        kinetic_energy_walls: 3e-7,
        elastic_energy: 4e-4,
        injected_power: 5e-5,
        contacts: 30,
        sliding_contacts: 4,
        wall_contacts: 8,
        coordination: 3.75,
        rattlers: 2,
        packing_fraction: 0.8125,
        transitions: [1, 2, 3, 4, 5, 6],
        wall_transitions: [0, 0, 0, 0, 7, 8],
        failed: true,
    }
}

fn alert() -> Alert {
    Alert {
        stamp: Time::now(),
        step: 11,
        time: 0.125,
        kind: Alert::KIND_PRECURSOR.into(),
        severity: Alert::WARN,
        value: 0.15,
        message: "M_s dropped by 15 % of its maximum".into(),
    }
}

fn diagnostics() -> DiagnosticArray {
    DiagnosticArray {
        header: std_msgs::Header {
            stamp: Time::now(),
            frame_id: "granular".into(),
        },
        status: vec![DiagnosticStatus {
            level: DiagnosticStatus::WARN,
            name: "publish_all".into(),
            message: "ok".into(),
            hardware_id: "sim".into(),
            values: vec![KeyValue {
                key: "n".into(),
                value: "16384".into(),
            }],
        }],
    }
}

fn send<M: RosMessage + std::fmt::Debug>(p: &Publisher<M>, m: M) -> Result<(), BoxError> {
    p.publish(m)
        .map_err(|e| format!("publish {}: {e:?}", M::NAME).into())
}

fn say(line: serde_json::Value) {
    let mut out = std::io::stdout().lock();
    writeln!(out, "{line}").ok();
    out.flush().ok();
}

fn schema_of<M: RosMessage>() -> (String, serde_json::Value) {
    let constants: serde_json::Map<String, serde_json::Value> = M::CONSTANTS
        .iter()
        .map(|(n, v)| {
            let v: serde_json::Value = serde_json::from_str(v).expect("constant literal is JSON");
            (n.to_string(), v)
        })
        .collect();
    (
        M::ros_type(),
        serde_json::json!({ "fields": M::FIELDS, "constants": constants }),
    )
}

fn print_schema() {
    let all: serde_json::Map<String, serde_json::Value> = [
        schema_of::<WallCommand>(),
        schema_of::<ParticleStates>(),
        schema_of::<Contacts>(),
        schema_of::<Walls>(),
        schema_of::<Observables>(),
        schema_of::<Alert>(),
        schema_of::<RunDescription>(),
        schema_of::<StiffnessReport>(),
        schema_of::<StructureReport>(),
        schema_of::<Clock>(),
        schema_of::<DiagnosticArray>(),
        schema_of::<DiagnosticStatus>(),
        schema_of::<KeyValue>(),
        schema_of::<std_msgs::Header>(),
        schema_of::<Time>(),
    ]
    .into_iter()
    .collect();
    say(serde_json::Value::Object(all));
}

fn main() -> Result<(), BoxError> {
    if std::env::args().nth(1).as_deref() == Some("--schema") {
        print_schema();
        return Ok(());
    }
    let run_for: f64 = std::env::var("PUBLISH_ALL_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(120.0);

    let context = granular_msgs::context_from_env()?;
    let mut node = context.new_node(
        NodeName::new("/granular_test", "publish_all")?,
        NodeOptions::new(),
    )?;
    let spinner = node.spinner()?;
    std::thread::spawn(move || smol::block_on(spinner.spin()));

    let rel = qos::reliable(10);
    macro_rules! publisher {
        ($ty:ty, $name:expr, $qos:expr) => {{
            let topic = create_topic::<$ty>(&node, $name, &$qos)?;
            node.create_publisher::<$ty>(&topic, None)?
        }};
    }

    // Latched: published now, before any subscriber exists.
    let run_pub: Publisher<RunDescription> =
        publisher!(RunDescription, "/test/run", qos::latched());
    send(&run_pub, run_description())?;

    let wc_pub = publisher!(WallCommand, "/test/wall_command", rel);
    let ps_pub = publisher!(ParticleStates, "/test/particles", rel);
    let c_pub = publisher!(Contacts, "/test/contacts", rel);
    let w_pub = publisher!(Walls, "/test/walls", rel);
    let o_pub = publisher!(Observables, "/test/observables", rel);
    let a_pub = publisher!(Alert, "/test/alerts", rel);
    let d_pub = publisher!(DiagnosticArray, "/test/diagnostics", rel);
    let clock_pub = publisher!(Clock, "/clock", qos::reliable(1));
    let be = qos::best_effort(1);
    let big1_pub = publisher!(ParticleStates, "/test/particles_1024", be);
    let big16_pub = publisher!(ParticleStates, "/test/particles_16384", be);

    let mut big1 = large_particles(1024);
    let mut big16 = large_particles(16384);
    say(serde_json::json!({
        "event": "sizes",
        "particles_1024": cdr_size(&big1),
        "particles_16384": cdr_size(&big16),
        "particles_small": cdr_size(&particles_small()),
        "contacts": cdr_size(&contacts()),
        "walls": cdr_size(&walls()),
        "observables": cdr_size(&observables()),
        "wall_command": cdr_size(&wall_command()),
        "alert": cdr_size(&alert()),
        "clock": cdr_size(&Clock::default()),
    }));

    // Wait for a subscriber on every small topic (poll the match count).
    let start = Instant::now();
    loop {
        let counts = [
            wc_pub.get_subscription_count(&node),
            ps_pub.get_subscription_count(&node),
            c_pub.get_subscription_count(&node),
            w_pub.get_subscription_count(&node),
            o_pub.get_subscription_count(&node),
            a_pub.get_subscription_count(&node),
            d_pub.get_subscription_count(&node),
        ];
        if counts.iter().all(|&c| c > 0) {
            break;
        }
        if start.elapsed() > Duration::from_secs(60) {
            say(serde_json::json!({"event": "timeout", "counts": counts}));
            std::process::exit(2);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    send(&wc_pub, wall_command())?;
    send(&ps_pub, particles_small())?;
    send(&c_pub, contacts())?;
    send(&w_pub, walls())?;
    send(&o_pub, observables())?;
    send(&a_pub, alert())?;
    send(&d_pub, diagnostics())?;
    say(serde_json::json!({"event": "matched", "after_s": start.elapsed().as_secs_f64()}));

    // 10 Hz streams until killed or run_for elapsed.
    let period = Duration::from_millis(100);
    let mut next = Instant::now();
    let mut step: u64 = 0;
    while start.elapsed().as_secs_f64() < run_for {
        step += 1;
        let t = 0.1 * step as f64;
        clock_pub
            .publish(Clock {
                clock: Time::from_secs_f64(t),
            })
            .ok();
        for (p, m) in [(&big1_pub, &mut big1), (&big16_pub, &mut big16)] {
            m.step = step;
            m.time = t;
            let mut sample = m.clone();
            sample.stamp = Time::now();
            p.publish(sample).ok();
        }
        next += period;
        if let Some(d) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    Ok(())
}
