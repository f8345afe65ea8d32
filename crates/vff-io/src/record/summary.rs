//! Reading a run log back: topics, message counts, duration and metadata, also from a file
//! that was cut short.

use alloc::collections::BTreeMap;
use alloc::string::String;
use alloc::vec::Vec;
use core::fmt;

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::{METADATA_NAME, METADATA_SCENARIO, RecordError};

/// One topic of a log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicSummary {
    /// The topic, e.g. `/grid`.
    pub topic: String,
    /// Its schema's name, e.g. `foxglove.Grid` (empty when the channel has no schema).
    pub schema_name: String,
    /// Its schema's encoding, e.g. `jsonschema`.
    pub schema_encoding: String,
    /// Its message encoding, e.g. `json`.
    pub message_encoding: String,
    /// Number of messages read.
    pub message_count: u64,
}

/// What [`summarize`] found in a log.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LogSummary {
    /// The topics, sorted by name.
    pub topics: Vec<TopicSummary>,
    /// Messages over all topics.
    pub message_count: u64,
    /// Log time of the first message, ns (`None` without messages).
    pub start_ns: Option<u64>,
    /// Log time of the last message, ns.
    pub end_ns: Option<u64>,
    /// The metadata records, in file order: name and key/value pairs.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// `true` when the summary section was read (a complete file); `false` when it was
    /// missing or unreadable and the records were scanned up to the first incomplete one
    /// (a truncated file: the counts cover its completed chunks).
    pub complete: bool,
}

impl LogSummary {
    /// Time from the first message to the last, s (0 without messages).
    pub fn duration(&self) -> f64 {
        match (self.start_ns, self.end_ns) {
            (Some(a), Some(b)) if b >= a => (b - a) as f64 * 1e-9,
            _ => 0.0,
        }
    }

    /// The topic named `topic`.
    pub fn topic(&self, topic: &str) -> Option<&TopicSummary> {
        self.topics.iter().find(|t| t.topic == topic)
    }

    /// The key/value pairs of the first metadata record named `name`.
    pub fn metadata(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, m)| m)
    }

    /// The scenario text the run came from (metadata `vff` / `scenario`), if recorded.
    pub fn scenario(&self) -> Option<&str> {
        self.metadata(METADATA_NAME)
            .and_then(|m| m.get(METADATA_SCENARIO))
            .map(String::as_str)
    }
}

impl fmt::Display for LogSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} messages on {} topics over {:.3} s{}",
            self.message_count,
            self.topics.len(),
            self.duration(),
            if self.complete {
                ""
            } else {
                " (no summary section: a truncated file, read up to its last complete chunk)"
            }
        )?;
        let width = self.topics.iter().map(|t| t.topic.len()).max().unwrap_or(0);
        for t in &self.topics {
            writeln!(
                f,
                "  {:width$}  {:24}  {:>8}",
                t.topic, t.schema_name, t.message_count
            )?;
        }
        for (name, m) in &self.metadata {
            writeln!(f, "metadata `{name}`: {} entries", m.len())?;
        }
        Ok(())
    }
}

/// Read the topics, message counts, duration and metadata of an MCAP log held in `bytes`.
///
/// Uses the summary section when the file has a valid one; otherwise (a file cut short, e.g.
/// by a killed run) scans the records from the start and stops cleanly at the first
/// incomplete or unreadable one, so every completed chunk counts. Never panics on a
/// truncated file; the only error is [`RecordError::NotMcap`] for bytes that do not start
/// with the MCAP magic (an empty file and one shorter than the 8-byte magic included: they
/// hold no log at all, not an incomplete one).
pub fn summarize(bytes: &[u8]) -> Result<LogSummary, RecordError> {
    let magic = mcap::MAGIC;
    if !bytes.starts_with(magic) {
        return Err(RecordError::NotMcap);
    }
    if let Ok(Some(summary)) = mcap::Summary::read(bytes)
        && let Some(s) = from_summary(bytes, &summary)
    {
        return Ok(s);
    }
    Ok(scan(bytes))
}

/// The summary from a file's summary section; `None` if it lacks statistics or a metadata
/// index does not resolve.
fn from_summary(bytes: &[u8], summary: &mcap::Summary) -> Option<LogSummary> {
    let stats = summary.stats.as_ref()?;
    let mut topics: Vec<TopicSummary> = summary
        .channels
        .values()
        .map(|c| TopicSummary {
            topic: c.topic.clone(),
            schema_name: c
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default(),
            schema_encoding: c
                .schema
                .as_ref()
                .map(|s| s.encoding.clone())
                .unwrap_or_default(),
            message_encoding: c.message_encoding.clone(),
            message_count: stats
                .channel_message_counts
                .get(&c.id)
                .copied()
                .unwrap_or(0),
        })
        .collect();
    topics.sort_by(|a, b| a.topic.cmp(&b.topic));
    let mut indexes = summary.metadata_indexes.clone();
    indexes.sort_by_key(|i| i.offset);
    let mut metadata = Vec::new();
    for index in &indexes {
        let m = mcap::read::metadata(bytes, index).ok()?;
        metadata.push((m.name, m.metadata));
    }
    let any = stats.message_count > 0;
    Some(LogSummary {
        topics,
        message_count: stats.message_count,
        start_ns: any.then_some(stats.message_start_time),
        end_ns: any.then_some(stats.message_end_time),
        metadata,
        complete: true,
    })
}

/// Largest record (outside a chunk's own record) a scan accepts, bytes: far above any
/// message a recorder writes (the largest grid is 2^26 cells: 128 MiB with its occupancy
/// field, 90 MB of base64 in the JSON logs before), low enough
/// that a corrupt length cannot demand an absurd allocation.
const MAX_RECORD_LENGTH: usize = 1 << 28;

/// The summary from scanning the records (chunks decompressed) up to the data end record or
/// the first incomplete or unreadable record.
fn scan(bytes: &[u8]) -> LogSummary {
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_record_length_limit(bytes.len().max(MAX_RECORD_LENGTH)),
    );
    let mut schemas: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let mut channels: BTreeMap<u16, (String, u16, String)> = BTreeMap::new();
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let mut out = LogSummary::default();
    let mut rest = bytes;
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(rest.len());
                let (head, tail) = rest.split_at(n);
                reader.insert(n).copy_from_slice(head);
                reader.notify_read(n);
                rest = tail;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                match mcap::parse_record(opcode, data) {
                    Ok(Record::Schema { header, .. }) => {
                        let _ = schemas.insert(header.id, (header.name, header.encoding));
                    }
                    Ok(Record::Channel(c)) => {
                        let _ = channels.insert(c.id, (c.topic, c.schema_id, c.message_encoding));
                    }
                    Ok(Record::Message { header, .. }) => {
                        *counts.entry(header.channel_id).or_insert(0) += 1;
                        out.message_count += 1;
                        let t = header.log_time;
                        out.start_ns = Some(out.start_ns.map_or(t, |s| s.min(t)));
                        out.end_ns = Some(out.end_ns.map_or(t, |e| e.max(t)));
                    }
                    Ok(Record::Metadata(m)) => out.metadata.push((m.name, m.metadata)),
                    Ok(Record::DataEnd(_)) | Err(_) => break,
                    Ok(_) => {}
                }
            }
            Err(_) => break,
        }
    }
    for (id, (topic, schema_id, message_encoding)) in channels {
        let (schema_name, schema_encoding) = schemas.get(&schema_id).cloned().unwrap_or_default();
        out.topics.push(TopicSummary {
            topic,
            schema_name,
            schema_encoding,
            message_encoding,
            message_count: counts.get(&id).copied().unwrap_or(0),
        });
    }
    out.topics.sort_by(|a, b| a.topic.cmp(&b.topic));
    out
}
