//! `recorder`: writes chosen topics to an MCAP file the way rosbag2 does:
//! profile `ros2`, one schema per message type (encoding `ros2msg`, the
//! `.msg` text with the definitions of the types it uses appended), channels
//! with message encoding `cdr` (the RTPS serialized payload: the 4-byte
//! encapsulation header, then CDR little endian).
//!
//! On SIGINT or SIGTERM it writes every sample received so far, finishes
//! the file (summary section: schemas, channels, statistics, chunk and
//! message indexes) and exits 0; a second signal ends it at once. Chunks are
//! also closed every `flush_period_s`, so a killed recorder leaves a file
//! readable up to the last flush.
//!
//! Exit status: 0 after a signal; 2 on a bad parameter or an output file
//! that cannot be created (before anything runs); 1 on a ROS or I/O error.

use byteorder::LittleEndian;
use granular_msgs::{diagnostic_msgs, msg, qos, rosgraph_msgs, RosMessage};
use granular_ros::{Declarations, RosNode, Startup};
use ros2_client::QosProfile;
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::sync::mpsc::{self, RecvTimeoutError, Sender};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

const ABOUT: &str = "recorder: writes the chosen topics to an MCAP file (ROS 2 schemas, CDR), \
finalized on SIGINT/SIGTERM.";

type BoxError = Box<dyn std::error::Error>;

/// CDR little endian, as RTPS frames a serialized payload (representation
/// identifier 0x0001, options 0).
const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

fn declarations() -> Declarations {
    let mut d = Declarations::new();
    d.string_list(
        "topics",
        &["run", "walls", "observables", "wall_command", "alerts", "/diagnostics"],
        "topics to record, each NAME (its type from the last name component: run, walls, \
         observables, wall_command, alerts, particles, contacts, clock, diagnostics) or \
         NAME:TYPE (e.g. my_walls:granular_msgs/msg/Walls); relative names resolve in the namespace",
    );
    d.string(
        "output",
        "run.mcap",
        "the MCAP file to write (replaced if it exists)",
    );
    d.float(
        "flush_period_s",
        1.0,
        "s",
        "wall-clock period at which the open chunk is written out; 0: only at the end",
    )
    .at_least(0.0);
    d
}

/// A received sample, serialized; `channel` is the index of its topic.
struct Sample {
    channel: u16,
    log_time: u64,
    data: Vec<u8>,
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Serializes every sample of `topic` (type `M`) and sends it to the writer.
fn subscribe<M>(
    ros: &mut RosNode,
    topic: &str,
    qos: QosProfile,
    channel: u16,
    tx: Sender<Sample>,
) -> Result<(), BoxError>
where
    M: RosMessage + serde::Serialize + Send + 'static,
{
    let sub = ros.subscription::<M>(topic, qos)?;
    let log = ros.log.clone();
    std::thread::Builder::new()
        .name(format!("rec-{topic}"))
        .spawn(move || {
            smol::block_on(async {
                loop {
                    match sub.async_take().await {
                        Ok((m, _info)) => {
                            let log_time = now_ns();
                            let mut data = CDR_LE_HEADER.to_vec();
                            match cdr_encoding::to_vec::<M, LittleEndian>(&m) {
                                Ok(body) => data.extend(body),
                                Err(e) => {
                                    log.error(format!("{}: cannot serialize: {e:?}", M::NAME));
                                    continue;
                                }
                            }
                            let s = Sample {
                                channel,
                                log_time,
                                data,
                            };
                            if tx.send(s).is_err() {
                                return;
                            }
                        }
                        Err(e) => log.warn(format!("{}: read error: {e:?}", M::NAME)),
                    }
                }
            })
        })?;
    Ok(())
}

/// The ROS types the recorder knows: (type, its name as a topic's last component).
const TYPES: &[(&str, &str)] = &[
    ("granular_msgs/msg/RunDescription", "run"),
    ("granular_msgs/msg/Walls", "walls"),
    ("granular_msgs/msg/Observables", "observables"),
    ("granular_msgs/msg/WallCommand", "wall_command"),
    ("granular_msgs/msg/Alert", "alerts"),
    ("granular_msgs/msg/ParticleStates", "particles"),
    ("granular_msgs/msg/Contacts", "contacts"),
    ("rosgraph_msgs/msg/Clock", "clock"),
    ("diagnostic_msgs/msg/DiagnosticArray", "diagnostics"),
];

/// `NAME` or `NAME:TYPE` to (topic name, ROS type).
fn topic_and_type(entry: &str) -> Result<(String, &'static str), String> {
    let (name, ty) = match entry.split_once(':') {
        Some((n, t)) => (n, Some(t)),
        None => (entry, None),
    };
    if name.is_empty() {
        return Err(format!("{entry:?}: empty topic name"));
    }
    let known = || TYPES.iter().map(|(t, _)| *t).collect::<Vec<_>>().join(", ");
    let found = match ty {
        Some(t) => TYPES
            .iter()
            .find(|(ty, _)| *ty == t)
            .ok_or_else(|| format!("{entry:?}: type {t:?} is not one of {}", known()))?,
        None => {
            let base = name.rsplit('/').next().unwrap_or(name);
            TYPES.iter().find(|(_, b)| *b == base).ok_or_else(|| {
                format!(
                    "{entry:?}: no type known for a topic named {base:?}; write NAME:TYPE with TYPE one of {}",
                    known()
                )
            })?
        }
    };
    Ok((name.to_string(), found.0))
}

/// Subscribes `topic` as `ty` and returns the type's schema (name, text).
fn subscribe_typed(
    ros: &mut RosNode,
    topic: &str,
    ty: &str,
    channel: u16,
    tx: Sender<Sample>,
) -> Result<(String, &'static str), BoxError> {
    fn go<M: RosMessage + serde::Serialize + Send + 'static>(
        ros: &mut RosNode,
        topic: &str,
        qos: QosProfile,
        channel: u16,
        tx: Sender<Sample>,
    ) -> Result<(String, &'static str), BoxError> {
        subscribe::<M>(ros, topic, qos, channel, tx)?;
        Ok((M::ros_type(), M::FULL_DEFINITION))
    }
    // QoS as the testbed's publishers offer it (a reliable reader would not
    // match a best-effort writer; the run description is latched).
    let r = qos::reliable(100);
    match ty {
        "granular_msgs/msg/RunDescription" => {
            go::<msg::RunDescription>(ros, topic, qos::latched(), channel, tx)
        }
        "granular_msgs/msg/Walls" => go::<msg::Walls>(ros, topic, r, channel, tx),
        "granular_msgs/msg/Observables" => go::<msg::Observables>(ros, topic, r, channel, tx),
        "granular_msgs/msg/WallCommand" => go::<msg::WallCommand>(ros, topic, r, channel, tx),
        "granular_msgs/msg/Alert" => go::<msg::Alert>(ros, topic, r, channel, tx),
        "granular_msgs/msg/ParticleStates" => {
            go::<msg::ParticleStates>(ros, topic, qos::best_effort(10), channel, tx)
        }
        "granular_msgs/msg/Contacts" => {
            go::<msg::Contacts>(ros, topic, qos::best_effort(10), channel, tx)
        }
        "rosgraph_msgs/msg/Clock" => go::<rosgraph_msgs::Clock>(ros, topic, r, channel, tx),
        "diagnostic_msgs/msg/DiagnosticArray" => {
            go::<diagnostic_msgs::DiagnosticArray>(ros, topic, r, channel, tx)
        }
        _ => unreachable!("checked by topic_and_type"),
    }
}

fn main() {
    let startup = Startup::from_env("recorder", ABOUT, &declarations());
    let p = &startup.params;
    let entries: Vec<(String, &'static str)> = p
        .str_list("topics")
        .iter()
        .map(|e| topic_and_type(e))
        .collect::<Result<_, _>>()
        .unwrap_or_else(|e| startup.fail(&p.error("topics", e)));
    if entries.is_empty() {
        startup.fail(&p.error("topics", "names no topic"));
    }
    let output = p.str("output").to_string();
    let flush_period = p.f64("flush_period_s");
    let file = std::fs::File::create(&output).unwrap_or_else(|e| {
        startup.fail(&p.error("output", format!("cannot create {output:?}: {e}")))
    });
    let ros = startup.start().unwrap_or_else(|e| {
        eprintln!("recorder: error: {e}");
        std::process::exit(1)
    });
    let code = match record(ros, file, &output, entries, flush_period) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("recorder: error: {e}");
            1
        }
    };
    std::process::exit(code)
}

fn record(
    mut ros: RosNode,
    file: std::fs::File,
    output: &str,
    entries: Vec<(String, &'static str)>,
    flush_period: f64,
) -> Result<(), BoxError> {
    let log = ros.log.clone();
    let mut writer = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(None)
        .create(BufWriter::new(file))?;
    let (tx, rx) = mpsc::channel::<Sample>();
    let mut topics = Vec::new();
    let mut channel_ids = Vec::new();
    for (name, ty) in &entries {
        let full = ros.resolve_topic(name);
        // Samples carry the index of their topic here; channel_ids maps it to MCAP's id.
        let index = topics.len() as u16;
        let (schema_name, definition) = subscribe_typed(&mut ros, name, ty, index, tx.clone())?;
        let schema = writer.add_schema(&schema_name, "ros2msg", definition.as_bytes())?;
        channel_ids.push(writer.add_channel(schema, &full, "cdr", &BTreeMap::new())?);
        topics.push(full);
    }
    drop(tx);
    log.info(format!("recording {} to {output}", topics.join(", ")));

    let mut sequence = vec![0u32; topics.len()];
    let mut count = 0u64;
    let mut write = |w: &mut mcap::Writer<_>, s: Sample| -> Result<(), BoxError> {
        let seq = &mut sequence[s.channel as usize];
        *seq = seq.wrapping_add(1);
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel_ids[s.channel as usize],
                sequence: *seq,
                log_time: s.log_time,
                // The receive time, as rosbag2 records it when the writer's is not known.
                publish_time: s.log_time,
            },
            &s.data,
        )?;
        count += 1;
        Ok(())
    };
    let mut last_flush = Instant::now();
    while !ros.shutdown_requested() {
        match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(s) => write(&mut writer, s)?,
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
        if flush_period > 0.0 && last_flush.elapsed().as_secs_f64() >= flush_period {
            writer.flush()?;
            last_flush = Instant::now();
        }
    }
    // Everything received before the signal, then the summary.
    for s in rx.try_iter() {
        write(&mut writer, s)?;
    }
    let summary = writer.finish()?;
    let stats = summary.stats.map(|s| s.message_count).unwrap_or(count);
    log.info(format!("wrote {stats} messages to {output}"));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_types_from_names() {
        assert_eq!(
            topic_and_type("walls").unwrap(),
            ("walls".into(), "granular_msgs/msg/Walls")
        );
        assert_eq!(
            topic_and_type("/run1/observables").unwrap().1,
            "granular_msgs/msg/Observables"
        );
        assert_eq!(
            topic_and_type("/diagnostics").unwrap().1,
            "diagnostic_msgs/msg/DiagnosticArray"
        );
        assert_eq!(
            topic_and_type("w2:granular_msgs/msg/Walls").unwrap(),
            ("w2".into(), "granular_msgs/msg/Walls")
        );
        assert!(topic_and_type("odometry")
            .unwrap_err()
            .contains("NAME:TYPE"));
        assert!(topic_and_type("w:std_msgs/msg/String")
            .unwrap_err()
            .contains("not one of"));
        assert!(topic_and_type(":granular_msgs/msg/Walls").is_err());
    }

    #[test]
    fn default_topics_resolve() {
        let d = declarations();
        let p = d
            .resolve::<&str>(&[], &[], "recorder", "/recorder")
            .unwrap();
        for t in p.str_list("topics") {
            topic_and_type(t).unwrap();
        }
    }
}
