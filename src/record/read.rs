//! Reading a recording back: every record from start to end, chunks opened, without needing the
//! summary section, so that a file cut short (a killed run's `.part`) yields everything up to the
//! last complete chunk.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use mcap::read::parse_record;
use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::{RecordError, TrialRecord};

#[derive(Debug, Clone)]
pub struct ChannelInfo {
    pub topic: String,
    pub message_encoding: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema: Vec<u8>,
}

#[derive(Debug, Clone)]
pub struct Message {
    pub channel: u16,
    pub sequence: u32,
    pub log_time_ns: u64,
    pub data: Vec<u8>,
}

#[derive(Debug, Clone)]
pub struct Attachment {
    pub name: String,
    pub media_type: String,
    pub data: Vec<u8>,
}

/// A recording as read.
#[derive(Debug, Clone)]
pub struct Recording {
    pub path: PathBuf,
    pub channels: BTreeMap<u16, ChannelInfo>,
    pub messages: Vec<Message>,
    /// Metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    pub attachments: Vec<Attachment>,
    /// The footer was reached: the file was finished.
    pub complete: bool,
    /// Where reading stopped early, and why.
    pub truncated: Option<String>,
}

impl Recording {
    /// The `graspsim` metadata record, typed.
    pub fn run_metadata(&self) -> Result<super::RunMetadata, super::metadata::MetadataError> {
        let m = self.metadata.get(super::metadata::NAME).ok_or_else(|| {
            super::metadata::MetadataError(
                "no graspsim metadata record: not a graspsim recording".into(),
            )
        })?;
        super::RunMetadata::from_map(m)
    }

    pub fn open(path: &Path) -> Result<Recording, RecordError> {
        let bytes = std::fs::read(path).map_err(|e| RecordError::Read {
            path: path.into(),
            message: e.to_string(),
        })?;
        Recording::from_bytes(path, &bytes)
    }

    /// Reads every record it can; a bad record ends the reading (noted in `truncated`), and
    /// only a file that is not MCAP at all is an error.
    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Recording, RecordError> {
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(RecordError::Read {
                path: path.into(),
                message: if bytes.is_empty() {
                    "the file is empty: not an MCAP recording".into()
                } else if mcap::MAGIC.starts_with(bytes) {
                    "the file ends inside the MCAP magic: not a recording".into()
                } else {
                    "not an MCAP file (it does not start with the MCAP magic)".into()
                },
            });
        }
        let mut reader = Records::new(bytes);
        let mut rec = Recording {
            path: path.into(),
            channels: BTreeMap::new(),
            messages: Vec::new(),
            metadata: BTreeMap::new(),
            attachments: Vec::new(),
            complete: false,
            truncated: None,
        };
        let mut schemas: HashMap<u16, (String, String, Vec<u8>)> = HashMap::new();
        let mut first = true;
        loop {
            let record = match reader.next() {
                None => break,
                Some(Ok(r)) => r,
                Some(Err(e)) => {
                    if first {
                        return Err(RecordError::Read {
                            path: path.into(),
                            message: format!("not an MCAP file ({e})"),
                        });
                    }
                    rec.truncated = Some(e.to_string());
                    break;
                }
            };
            first = false;
            match record {
                Record::Schema { header, data } => {
                    schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
                }
                Record::Channel(c) => {
                    let (schema_name, schema_encoding, schema) =
                        schemas.get(&c.schema_id).cloned().unwrap_or_default();
                    rec.channels.insert(
                        c.id,
                        ChannelInfo {
                            topic: c.topic,
                            message_encoding: c.message_encoding,
                            schema_name,
                            schema_encoding,
                            schema,
                        },
                    );
                }
                Record::Message { header, data } => rec.messages.push(Message {
                    channel: header.channel_id,
                    sequence: header.sequence,
                    log_time_ns: header.log_time,
                    data: data.into_owned(),
                }),
                Record::Metadata(m) => {
                    rec.metadata.insert(m.name, m.metadata);
                }
                Record::Attachment { header, data, .. } => rec.attachments.push(Attachment {
                    name: header.name,
                    media_type: header.media_type,
                    data: data.into_owned(),
                }),
                Record::Footer(_) => rec.complete = true,
                _ => {}
            }
        }
        if !rec.complete && rec.truncated.is_none() {
            rec.truncated = Some("the file ends before its footer".into());
        }
        Ok(rec)
    }

    /// The messages on `topic`, in file order.
    pub fn on<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a Message> + 'a {
        self.messages.iter().filter(move |m| {
            self.channels
                .get(&m.channel)
                .is_some_and(|c| c.topic == topic)
        })
    }

    /// Every `/trial` record.
    pub fn trials(&self) -> Result<Vec<TrialRecord>, RecordError> {
        self.on(super::Topic::Trial.name())
            .map(|m| {
                serde_json::from_slice(&m.data).map_err(|e| RecordError::Read {
                    path: self.path.clone(),
                    message: format!("a /trial message does not decode: {e}"),
                })
            })
            .collect()
    }
}

/// The largest record (or chunk content) read: a corrupt length field must not become a
/// terabyte allocation. Records graspsim writes are a few MB.
pub const MAX_RECORD_BYTES: usize = 1 << 30;

/// Every record from start to end, chunks opened, lengths bounded.
struct Records<'a> {
    buf: &'a [u8],
    reader: LinearReader,
}

impl<'a> Records<'a> {
    fn new(buf: &'a [u8]) -> Records<'a> {
        let limit = MAX_RECORD_BYTES.min(buf.len().saturating_mul(200).max(64 << 20));
        Records {
            buf,
            reader: LinearReader::new_with_options(
                LinearReaderOptions::default()
                    .with_skip_end_magic(true)
                    .with_record_length_limit(limit),
            ),
        }
    }
}

impl Iterator for Records<'_> {
    type Item = mcap::McapResult<Record<'static>>;

    fn next(&mut self) -> Option<Self::Item> {
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let len = need.min(self.buf.len());
                    self.reader.insert(len).copy_from_slice(&self.buf[..len]);
                    self.reader.notify_read(len);
                    self.buf = &self.buf[len..];
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    return Some(parse_record(opcode, data).map(|r| r.into_owned()))
                }
                Err(e) => return Some(Err(e)),
            }
        }
        None
    }
}
