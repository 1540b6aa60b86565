//! `messages(path)`: every message of every topic of a session file, as plain Python values.
//!
//! Messages of engram's channels are decoded by `engram-bus`'s schema registry and given as
//! the dict a ROS 2 reader would decode from their CDR (`engram_replay::message_to_json`: the
//! field names of their `.msg` definitions); messages of other channels (the scene, `/tf`) are
//! given as their encoded bytes with the channel's schema name. A damaged file yields every
//! message of its whole chunks, then warns (`DamagedSessionWarning`).

use std::path::PathBuf;

use engram_bus::schema::Message;
use engram_replay::{Item, SessionReader};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

use crate::PyEngramError;

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Messages>()?;
    m.add_class::<RecordedMessage>()?;
    m.add_function(wrap_pyfunction!(messages, m)?)?;
    Ok(())
}

/// `value` as the Python value `json.loads` would give.
pub(crate) fn json_to_py(py: Python<'_>, value: &serde_json::Value) -> PyResult<Py<PyAny>> {
    use serde_json::Value;
    Ok(match value {
        Value::Null => py.None(),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any().unbind(),
        Value::Number(n) => {
            if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any().unbind()
            } else if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any().unbind()
            } else {
                n.as_f64()
                    .unwrap_or(f64::NAN)
                    .into_pyobject(py)?
                    .into_any()
                    .unbind()
            }
        }
        Value::String(s) => s.into_pyobject(py)?.into_any().unbind(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for v in items {
                list.append(json_to_py(py, v)?)?;
            }
            list.into_any().unbind()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (k, v) in map {
                dict.set_item(k, json_to_py(py, v)?)?;
            }
            dict.into_any().unbind()
        }
    })
}

/// One recorded message.
#[pyclass(frozen, get_all, module = "engram")]
pub struct RecordedMessage {
    /// Its topic (`/sensors`, `/tf`, …).
    pub topic: String,
    /// Its channel's schema name (`engram_msgs/msg/SensorFrame`, …).
    pub schema: String,
    /// Log time, ns (engram's messages: their stamp).
    pub log_time: u64,
    /// Publish time, ns.
    pub publish_time: u64,
    /// The message as a dict of its fields (engram's channels), else `None`.
    pub value: Py<PyAny>,
    /// The encoded message (CDR): `bytes`.
    pub data: Py<PyAny>,
}

#[pymethods]
impl RecordedMessage {
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "RecordedMessage(topic={:?}, log_time={}, value={})",
            self.topic,
            self.log_time,
            self.value.bind(py).repr()?
        ))
    }
}

/// The iterator `messages(path)` returns: [`RecordedMessage`]s in file order.
#[pyclass(unsendable, module = "engram")]
pub struct Messages {
    path: String,
    reader: SessionReader<std::io::BufReader<std::fs::File>>,
    /// Topics of engram channels whose messages did not decode, counted.
    undecodable: u64,
    done: bool,
}

#[pymethods]
impl Messages {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__(&mut self, py: Python<'_>) -> PyResult<Option<RecordedMessage>> {
        if self.done {
            return Ok(None);
        }
        loop {
            let Some(item) = self.reader.next() else {
                self.done = true;
                let ending = self
                    .reader
                    .ending()
                    .cloned()
                    .unwrap_or(engram_replay::Ending::Complete);
                if let (_, Some(d), offset) = crate::session::status_of(&ending) {
                    crate::session::warn_damage(py, &self.path, &d, offset)?;
                }
                return Ok(None);
            };
            let Item::Message(m) = item.map_err(PyEngramError::from)? else {
                continue;
            };
            let value = match m.channel.engram.map(|ch| Message::decode(ch, &m.data)) {
                Some(Ok(msg)) => json_to_py(py, &engram_replay::message_to_json(&msg))?,
                Some(Err(_)) => {
                    self.undecodable += 1;
                    py.None()
                }
                None => py.None(),
            };
            return Ok(Some(RecordedMessage {
                topic: m.channel.topic.clone(),
                schema: m.channel.schema_name.clone(),
                log_time: m.log_time,
                publish_time: m.publish_time,
                value,
                data: PyBytes::new(py, &m.data).into_any().unbind(),
            }));
        }
    }

    /// `complete`, `summary damaged` or `damaged`; `None` until the iterator is exhausted.
    #[getter]
    fn status(&self) -> Option<&'static str> {
        self.reader.ending().map(|e| crate::session::status_of(e).0)
    }

    /// What is wrong with the file, once the iterator is exhausted.
    #[getter]
    fn damage(&self) -> Option<String> {
        self.reader
            .ending()
            .and_then(|e| crate::session::status_of(e).1)
    }

    /// Messages of engram channels that did not decode (given with `value = None`).
    #[getter]
    fn undecodable(&self) -> u64 {
        self.undecodable
    }
}

/// Every message of every topic of the session file at `path`, in file order.
#[pyfunction]
fn messages(path: PathBuf) -> PyResult<Messages> {
    let reader = SessionReader::open(&path).map_err(PyEngramError::from)?;
    Ok(Messages {
        path: path.display().to_string(),
        reader,
        undecodable: 0,
        done: false,
    })
}
