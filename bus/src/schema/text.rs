//! A message as YAML text, the way `ros2 topic echo` prints one: `field: value` lines in the
//! names and order of its ROS 2 definition ([`Message::fields`]), `stamp` as a nested mapping
//! of `sec` and `nanosec`, a `float32[]` as one `- value` line per entry (`[]` when empty),
//! booleans as `true`/`false`. `engram echo` prints this, and the JSON view with the same
//! [`Selection`].
//!
//! Floats print so they parse back to the same value: the shortest decimal that round-trips
//! (`0.547`, never the `0.5469999909400940` of a widened `float32`), always with a `.` so no
//! YAML reader takes a float for an integer (`1.0`), an exponent with a sign (`1.0e-5`), and
//! NaN and the infinities as YAML's `.nan`, `.inf` and `-.inf`.
//!
//! ```
//! use engram_bus::schema::text::{yaml, Selection};
//! use engram_bus::schema::{Channel, Message};
//! use engram_bus::SensorHeader;
//!
//! let header = SensorHeader { seq: 48, stamp_ns: 2_400_000_000, episode: 0, len: 2 };
//! let m = Message::Sensors { header, values: vec![0.547, 1.0] };
//! assert_eq!(
//!     yaml(&m, &Selection::all()),
//!     "stamp:\n  sec: 2\n  nanosec: 400000000\nseq: 48\nepisode: 0\nvalues:\n- 0.547\n- 1.0\n"
//! );
//! let some = Selection::new(Channel::Sensors, ["seq", "stamp.sec"]).unwrap();
//! assert_eq!(yaml(&m, &some), "stamp:\n  sec: 2\nseq: 48\n");
//! ```

use std::fmt::Write as _;

use crate::schema::{Channel, FieldValue, Message, Topic, TopicFn};

/// The members of a `builtin_interfaces/Time` field, in order.
pub const TIME_MEMBERS: [&str; 2] = ["sec", "nanosec"];

/// A `--field` name that the topic's message does not have.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "`{name}` is not a field of `{topic}` ({schema}); its fields: {}",
    fields.join(", ")
)]
pub struct UnknownField {
    /// The name asked for.
    pub name: String,
    /// The topic.
    pub topic: &'static str,
    /// Its ROS 2 type.
    pub schema: &'static str,
    /// What could have been asked for ([`field_paths`]).
    pub fields: Vec<String>,
}

/// Which fields of a message to show: all of them, or the ones named (a field, or a member of
/// a stamp: `stamp.sec`). Shown fields keep the message's order, whatever the order of the
/// names; a name given twice shows once.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Selection {
    /// (field, member) pairs; empty: every field.
    names: Vec<(String, Option<String>)>,
}

/// How much of one field a [`Selection`] shows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Pick<'a> {
    /// The whole field.
    All,
    /// These members of a stamp (`sec`, `nanosec`), in the order given.
    Members(Vec<&'a str>),
}

impl Pick<'_> {
    /// Whether member `name` of the field shows.
    pub fn shows(&self, name: &str) -> bool {
        match self {
            Pick::All => true,
            Pick::Members(m) => m.contains(&name),
        }
    }
}

impl Selection {
    /// Every field.
    pub fn all() -> Self {
        Selection::default()
    }

    /// The fields `names` of `channel`'s message (none: every field); a name it does not have
    /// is an [`UnknownField`] that lists the ones it has.
    pub fn new<S: AsRef<str>>(
        channel: Channel,
        names: impl IntoIterator<Item = S>,
    ) -> Result<Self, UnknownField> {
        let fields = template(channel).fields();
        let mut selection = Selection::all();
        for name in names {
            let name = name.as_ref().trim();
            let (top, member) = match name.split_once('.') {
                Some((top, member)) => (top, Some(member)),
                None => (name, None),
            };
            let known = fields
                .iter()
                .find(|(n, _)| *n == top)
                .is_some_and(|(_, v)| {
                    member.is_none_or(|m| {
                        matches!(v, FieldValue::Time { .. }) && TIME_MEMBERS.contains(&m)
                    })
                });
            if !known {
                return Err(UnknownField {
                    name: name.to_string(),
                    topic: channel.name(),
                    schema: channel.schema_name(),
                    fields: field_paths(channel),
                });
            }
            selection
                .names
                .push((top.to_string(), member.map(str::to_string)));
        }
        Ok(selection)
    }

    /// Whether every field shows.
    pub fn is_all(&self) -> bool {
        self.names.is_empty()
    }

    /// How much of field `name` shows (`None`: nothing).
    pub fn pick(&self, name: &str) -> Option<Pick<'_>> {
        if self.names.is_empty() {
            return Some(Pick::All);
        }
        let mut members = Vec::new();
        for (top, member) in &self.names {
            if top != name {
                continue;
            }
            match member {
                None => return Some(Pick::All),
                Some(m) if !members.contains(&m.as_str()) => members.push(m.as_str()),
                Some(_) => {}
            }
        }
        (!members.is_empty()).then_some(Pick::Members(members))
    }
}

/// The names [`Selection::new`] takes for `channel`: its fields in order, each stamp followed by
/// its members (`stamp`, `stamp.sec`, `stamp.nanosec`, `seq`, …).
pub fn field_paths(channel: Channel) -> Vec<String> {
    let mut out = Vec::new();
    for (name, value) in template(channel).fields() {
        out.push(name.to_string());
        if matches!(value, FieldValue::Time { .. }) {
            out.extend(TIME_MEMBERS.iter().map(|m| format!("{name}.{m}")));
        }
    }
    out
}

/// A message of `channel` with default values: its field list.
fn template(channel: Channel) -> Message {
    struct Make;
    impl TopicFn for Make {
        type Output = Message;
        fn call<T: Topic>(self) -> Message {
            T::default().into_message(Vec::new())
        }
    }
    channel.dispatch(Make)
}

/// The fields of `m` that `selection` shows, as a YAML block mapping (one `name: value` line per
/// scalar, a line per member or entry below a stamp or array), each line ending in `\n`.
pub fn yaml(m: &Message, selection: &Selection) -> String {
    let mut out = String::new();
    for (name, value) in m.fields() {
        let Some(pick) = selection.pick(name) else {
            continue;
        };
        // Writing to a String never fails.
        let _ = match value {
            FieldValue::Time { sec, nanosec } => {
                let _ = writeln!(out, "{name}:");
                for (member, v) in TIME_MEMBERS.iter().zip([sec as i64, nanosec as i64]) {
                    if pick.shows(member) {
                        let _ = writeln!(out, "  {member}: {v}");
                    }
                }
                Ok(())
            }
            FieldValue::Bool(b) => writeln!(out, "{name}: {b}"),
            FieldValue::Unsigned(u) => writeln!(out, "{name}: {u}"),
            FieldValue::Signed(i) => writeln!(out, "{name}: {i}"),
            FieldValue::F32(x) => writeln!(out, "{name}: {}", yaml_f32(x)),
            FieldValue::F64(x) => writeln!(out, "{name}: {}", yaml_f64(x)),
            FieldValue::F32s(xs) if xs.is_empty() => writeln!(out, "{name}: []"),
            FieldValue::F32s(xs) => {
                let _ = writeln!(out, "{name}:");
                for x in xs {
                    let _ = writeln!(out, "- {}", yaml_f32(x));
                }
                Ok(())
            }
        };
    }
    out
}

/// A `float32` as a YAML float that parses back to `x` (see the module doc).
pub fn yaml_f32(x: f32) -> String {
    if x.is_finite() {
        yaml_finite(format!("{x:?}"))
    } else {
        non_finite(x.is_nan(), x < 0.0)
    }
}

/// A `float64` as a YAML float that parses back to `x` (see the module doc).
pub fn yaml_f64(x: f64) -> String {
    if x.is_finite() {
        yaml_finite(format!("{x:?}"))
    } else {
        non_finite(x.is_nan(), x < 0.0)
    }
}

fn non_finite(nan: bool, negative: bool) -> String {
    match (nan, negative) {
        (true, _) => ".nan",
        (false, false) => ".inf",
        (false, true) => "-.inf",
    }
    .to_string()
}

/// Rust's shortest round-trip `Debug` text (`1.0`, `0.547`, `1e-5`, `1.5e20`) with the `.` and
/// the exponent's sign YAML 1.1 wants (`1.0e-5`, `1.5e+20`).
fn yaml_finite(debug: String) -> String {
    let Some((mantissa, exponent)) = debug.split_once('e') else {
        return debug;
    };
    let dot = if mantissa.contains('.') { "" } else { ".0" };
    let sign = if exponent.starts_with('-') { "" } else { "+" };
    format!("{mantissa}{dot}e{sign}{exponent}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::{EventHeader, MotorCommand, Odometry, SensorHeader};

    fn sensors(values: Vec<f32>) -> Message {
        let header = SensorHeader {
            seq: 48,
            stamp_ns: 2_400_000_000,
            episode: 3,
            len: values.len() as u32,
        };
        Message::Sensors { header, values }
    }

    #[test]
    fn every_field_in_ros_order_with_a_nested_stamp_and_one_line_per_entry() {
        assert_eq!(
            yaml(&sensors(vec![0.547, -0.25, 1.0]), &Selection::all()),
            "stamp:\n  sec: 2\n  nanosec: 400000000\nseq: 48\nepisode: 3\n\
             values:\n- 0.547\n- -0.25\n- 1.0\n"
        );
        assert_eq!(
            yaml(&sensors(Vec::new()), &Selection::all()),
            "stamp:\n  sec: 2\n  nanosec: 400000000\nseq: 48\nepisode: 3\nvalues: []\n"
        );
    }

    #[test]
    fn booleans_signed_values_and_float64s() {
        let header = EventHeader {
            seq: 1,
            winner: -1,
            model_count: 2,
            is_event: 1,
            ..Default::default()
        };
        let text = yaml(
            &Message::Events {
                header,
                model_vector: vec![],
            },
            &Selection::all(),
        );
        assert!(text.contains("\nwinner: -1\nmodel_count: 2\nis_event: true\nstable: false\nallocated: false\nmodel_vector: []\n"), "{text}");
        let odo = Message::Odometry(Odometry {
            x: 0.1,
            y: -2.0,
            theta: 1e-7,
            ..Default::default()
        });
        let text = yaml(&odo, &Selection::all());
        assert!(
            text.ends_with("x: 0.1\ny: -2.0\ntheta: 1.0e-7\nv: 0.0\nomega: 0.0\n"),
            "{text}"
        );
    }

    #[test]
    fn floats_round_trip_and_non_finite_ones_are_yaml_specials() {
        for x in [
            0.547f32,
            0.1,
            1.0,
            -3.5,
            1e-5,
            1.5e20,
            f32::MIN_POSITIVE,
            f32::MAX,
            f32::EPSILON,
        ] {
            let s = yaml_f32(x);
            assert!(s.contains('.'), "{s}");
            assert_eq!(s.parse::<f32>().unwrap(), x, "{s}");
        }
        assert_eq!(yaml_f32(0.547), "0.547");
        assert_eq!(yaml_f32(1e-5), "1.0e-5");
        assert_eq!(yaml_f32(1.5e20), "1.5e+20");
        assert_eq!(yaml_f64(0.1), "0.1");
        assert_eq!(yaml_f64(1e300), "1.0e+300");
        assert_eq!(yaml_f32(f32::NAN), ".nan");
        assert_eq!(yaml_f32(f32::INFINITY), ".inf");
        assert_eq!(yaml_f64(f64::NEG_INFINITY), "-.inf");
        let motor = Message::Motor(MotorCommand {
            left: f32::NAN,
            right: f32::NEG_INFINITY,
            ..Default::default()
        });
        let text = yaml(&motor, &Selection::all());
        assert!(text.ends_with("left: .nan\nright: -.inf\n"), "{text}");
    }

    #[test]
    fn a_selection_shows_the_named_fields_in_message_order() {
        let m = sensors(vec![0.5]);
        let s = Selection::new(Channel::Sensors, ["values", "seq"]).unwrap();
        assert_eq!(yaml(&m, &s), "seq: 48\nvalues:\n- 0.5\n");
        let s = Selection::new(Channel::Sensors, ["stamp.nanosec", "stamp.nanosec"]).unwrap();
        assert_eq!(yaml(&m, &s), "stamp:\n  nanosec: 400000000\n");
        let s = Selection::new(Channel::Sensors, ["stamp.sec", "stamp"]).unwrap();
        assert_eq!(yaml(&m, &s), "stamp:\n  sec: 2\n  nanosec: 400000000\n");
        assert_eq!(s.pick("stamp"), Some(Pick::All));
        assert_eq!(s.pick("seq"), None);
        let none: [&str; 0] = [];
        assert!(Selection::new(Channel::Sensors, none).unwrap().is_all());
    }

    #[test]
    fn an_unknown_field_lists_the_fields_of_the_message() {
        let e = Selection::new(Channel::Sensors, ["seq", "light"]).unwrap_err();
        assert_eq!(e.name, "light");
        assert_eq!(
            e.to_string(),
            "`light` is not a field of `sensors` (engram_msgs/msg/SensorFrame); its fields: \
             stamp, stamp.sec, stamp.nanosec, seq, episode, values"
        );
        // A member of a field that has none, or not a member of a stamp.
        assert!(Selection::new(Channel::Sensors, ["seq.sec"]).is_err());
        assert!(Selection::new(Channel::Sensors, ["stamp.ns"]).is_err());
        assert!(Selection::new(Channel::Sensors, [""]).is_err());
    }

    #[test]
    fn every_topic_lists_its_fields() {
        for ch in Channel::ALL {
            let paths = field_paths(ch);
            assert_eq!(
                &paths[..4],
                ["stamp", "stamp.sec", "stamp.nanosec", "seq"],
                "{ch}"
            );
            assert!(Selection::new(ch, &paths).is_ok(), "{ch}");
        }
        assert_eq!(
            field_paths(Channel::Motor)[5..],
            ["behavior", "feasible_mask", "decision", "left", "right"]
        );
    }
}
