//! The network form of the messages: an explicit little-endian codec for [`Sensing`],
//! [`Command`] and [`AgentConfig`], and the key layout of a run over Zenoh ([`keys`]).
//!
//! Shared memory carries the `#[repr(C)]` structs as they are; a network never does (the
//! other host may have another byte order, padding or build). Every message is
//! `[version, kind, fields...]`: one [`WIRE_VERSION`] byte, one [`Kind`] byte, then every
//! field in declaration order, integers and `f64`s little-endian, nothing implicit (reserved
//! fields are carried too, so a body is exactly `size_of` the struct). A decoder refuses a
//! message of another version, kind or length with a [`WireError`] that says which.
//! The table of offsets is in `docs/zenoh.md`.

use crate::{
    AgentConfig, Circulation, Command, ControllerKind, ControllerParams, MAX_NEIGHBOURS, Point2,
    SensedObstacle, Sensing,
};

/// The codec version this build speaks (byte 0 of every message).
pub const WIRE_VERSION: u8 = 1;
/// Bytes before a message's fields: version and kind.
pub const HEADER_LEN: usize = 2;

/// What a message holds (byte 1 of every message).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    Sensing = 1,
    Command = 2,
    AgentConfig = 3,
    /// The server ends the run: the agent exits 0. No fields.
    Stop = 4,
    /// Agent -> server when it joins: the controller it runs and its version
    /// ([`AgentHello`]). Added without a version change: no earlier message changed, and a
    /// server that never hears one says so (`unreported_robots` in the summary).
    Hello = 5,
}

impl Kind {
    const fn name(self) -> &'static str {
        match self {
            Kind::Sensing => "Sensing",
            Kind::Command => "Command",
            Kind::AgentConfig => "AgentConfig",
            Kind::Stop => "Stop",
            Kind::Hello => "Hello",
        }
    }

    /// Length of this kind's fields (the struct's size: every field, reserved ones too).
    pub const fn body_len(self) -> usize {
        match self {
            Kind::Sensing => SENSING_LEN,
            Kind::Command => COMMAND_LEN,
            Kind::AgentConfig => CONFIG_LEN,
            Kind::Stop => 0,
            Kind::Hello => HELLO_LEN,
        }
    }
}

const POINT_LEN: usize = 16;
const SENSING_LEN: usize =
    8 + 8 + 4 + 4 + POINT_LEN + (2 * POINT_LEN + 8) + 4 + 4 + 2 * MAX_NEIGHBOURS * POINT_LEN;
const COMMAND_LEN: usize = 4 + 4 + 8 + POINT_LEN;
const CONFIG_LEN: usize = 4 + 4 + POINT_LEN + 4 + 4 + 7 * 8;
/// Bytes of an [`AgentHello`]'s controller name, then of its version, UTF-8 padded with NULs.
pub const HELLO_NAME_LEN: usize = 64;
pub const HELLO_VERSION_LEN: usize = 32;
const HELLO_LEN: usize = HELLO_NAME_LEN + HELLO_VERSION_LEN;

/// What an agent says it runs when it joins: a controller name (`modified-nsb`, or a user's
/// own, e.g. `myctl.py:controller`) and the version of the program that runs it
/// (`robot-agent 0.1.0`, `rendezvous_agent 0.1.0 (Python 3.11.2)`). Longer text is cut at
/// a character boundary to [`HELLO_NAME_LEN`] and [`HELLO_VERSION_LEN`] bytes.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
pub struct AgentHello {
    pub controller: String,
    pub version: String,
}

impl AgentHello {
    pub fn new(controller: &str, version: &str) -> Self {
        Self {
            controller: cut(controller, HELLO_NAME_LEN).into(),
            version: cut(version, HELLO_VERSION_LEN).into(),
        }
    }
}

/// `s` cut to at most `max` bytes at a character boundary.
fn cut(s: &str, max: usize) -> &str {
    let mut end = s.len().min(max);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

/// A message that this build cannot read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    #[error("wire version {got}, this build speaks {WIRE_VERSION}")]
    Version { got: u8 },
    #[error("expected a {expected} message, got kind byte {got}")]
    Kind { expected: &'static str, got: u8 },
    #[error("{what} message of {got} bytes, expected {expected}")]
    Length {
        what: &'static str,
        got: usize,
        expected: usize,
    },
    #[error("{what} message: field {field} has no meaning for value {value}")]
    Value {
        what: &'static str,
        field: &'static str,
        value: u32,
    },
}

/// Appends fields little-endian.
struct Writer<'a>(&'a mut Vec<u8>);

impl Writer<'_> {
    fn start(out: &mut Vec<u8>, kind: Kind) -> Writer<'_> {
        out.clear();
        out.reserve(HEADER_LEN + kind.body_len());
        out.extend_from_slice(&[WIRE_VERSION, kind as u8]);
        Writer(out)
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn point(&mut self, p: Point2) {
        let Point2 { x, y } = p;
        self.f64(x);
        self.f64(y);
    }
}

/// Reads fields little-endian from a body whose length was checked.
struct Reader<'a> {
    rest: &'a [u8],
}

impl<'a> Reader<'a> {
    /// Checks version, kind and length, and returns a reader over the fields.
    fn open(bytes: &'a [u8], kind: Kind) -> Result<Self, WireError> {
        let what = kind.name();
        let expected = HEADER_LEN + kind.body_len();
        let (&version, rest) = bytes.split_first().ok_or(WireError::Length {
            what,
            got: 0,
            expected,
        })?;
        if version != WIRE_VERSION {
            return Err(WireError::Version { got: version });
        }
        let (&got_kind, body) = rest.split_first().ok_or(WireError::Length {
            what,
            got: bytes.len(),
            expected,
        })?;
        if got_kind != kind as u8 {
            return Err(WireError::Kind {
                expected: what,
                got: got_kind,
            });
        }
        if bytes.len() != expected {
            return Err(WireError::Length {
                what,
                got: bytes.len(),
                expected,
            });
        }
        Ok(Self { rest: body })
    }
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let (head, rest) = self.rest.split_at(N);
        self.rest = rest;
        head.try_into().expect("length checked on open")
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
    fn point(&mut self) -> Point2 {
        let x = self.f64();
        let y = self.f64();
        Point2 { x, y }
    }
    fn points(&mut self) -> [Point2; MAX_NEIGHBOURS] {
        std::array::from_fn(|_| self.point())
    }
}

/// Writes `s` into `out` (cleared first; reuse one buffer per tick).
pub fn encode_sensing(s: &Sensing, out: &mut Vec<u8>) {
    // No `..`: a field added to `Sensing` fails to compile here until the codec carries it.
    let Sensing {
        tick,
        sim_time,
        robot_id,
        has_obstacle,
        position,
        obstacle,
        neighbour_count,
        _reserved,
        neighbours,
        neighbour_velocities,
    } = *s;
    let SensedObstacle {
        point,
        normal,
        distance,
    } = obstacle;
    let mut w = Writer::start(out, Kind::Sensing);
    w.u64(tick);
    w.f64(sim_time);
    w.u32(robot_id);
    w.u32(has_obstacle);
    w.point(position);
    w.point(point);
    w.point(normal);
    w.f64(distance);
    w.u32(neighbour_count);
    w.u32(_reserved);
    neighbours.into_iter().for_each(|p| w.point(p));
    neighbour_velocities.into_iter().for_each(|p| w.point(p));
}

pub fn decode_sensing(bytes: &[u8]) -> Result<Sensing, WireError> {
    let mut r = Reader::open(bytes, Kind::Sensing)?;
    Ok(Sensing {
        tick: r.u64(),
        sim_time: r.f64(),
        robot_id: r.u32(),
        has_obstacle: r.u32(),
        position: r.point(),
        obstacle: SensedObstacle {
            point: r.point(),
            normal: r.point(),
            distance: r.f64(),
        },
        neighbour_count: r.u32(),
        _reserved: r.u32(),
        neighbours: r.points(),
        neighbour_velocities: r.points(),
    })
}

pub fn encode_command(c: &Command, out: &mut Vec<u8>) {
    let Command {
        robot_id,
        mode,
        tick,
        velocity,
    } = *c;
    let mut w = Writer::start(out, Kind::Command);
    w.u32(robot_id);
    w.u32(mode);
    w.u64(tick);
    w.point(velocity);
}

/// The mode is carried as its number: an unknown one makes the command invalid later
/// (`Command::validated_mode`), as over shared memory, rather than unreadable here.
pub fn decode_command(bytes: &[u8]) -> Result<Command, WireError> {
    let mut r = Reader::open(bytes, Kind::Command)?;
    Ok(Command {
        robot_id: r.u32(),
        mode: r.u32(),
        tick: r.u64(),
        velocity: r.point(),
    })
}

pub fn encode_config(c: &AgentConfig, out: &mut Vec<u8>) {
    let AgentConfig {
        robot_id,
        _reserved,
        goal,
        params,
    } = *c;
    let ControllerParams {
        kind,
        circulation,
        k_gtg,
        lambda_ob,
        k_fw,
        safe_distance,
        max_speed,
        gamma,
        barrier_distance,
    } = params;
    let mut w = Writer::start(out, Kind::AgentConfig);
    w.u32(robot_id);
    w.u32(_reserved);
    w.point(goal);
    w.u32(kind as u32);
    w.u32(circulation as u32);
    [
        k_gtg,
        lambda_ob,
        k_fw,
        safe_distance,
        max_speed,
        gamma,
        barrier_distance,
    ]
    .into_iter()
    .for_each(|v| w.f64(v));
}

pub fn decode_config(bytes: &[u8]) -> Result<AgentConfig, WireError> {
    let mut r = Reader::open(bytes, Kind::AgentConfig)?;
    let robot_id = r.u32();
    let _reserved = r.u32();
    let goal = r.point();
    let bad = |field, value| WireError::Value {
        what: "AgentConfig",
        field,
        value,
    };
    let k = r.u32();
    let kind = ControllerKind::ALL
        .into_iter()
        .find(|c| *c as u32 == k)
        .ok_or(bad("params.kind", k))?;
    let c = r.u32();
    let circulation = Circulation::ALL
        .into_iter()
        .find(|x| *x as u32 == c)
        .ok_or(bad("params.circulation", c))?;
    let params = ControllerParams {
        kind,
        circulation,
        k_gtg: r.f64(),
        lambda_ob: r.f64(),
        k_fw: r.f64(),
        safe_distance: r.f64(),
        max_speed: r.f64(),
        gamma: r.f64(),
        barrier_distance: r.f64(),
    };
    Ok(AgentConfig {
        robot_id,
        _reserved,
        goal,
        params,
    })
}

/// The server's "stop": header only.
pub fn encode_stop() -> Vec<u8> {
    vec![WIRE_VERSION, Kind::Stop as u8]
}

pub fn decode_stop(bytes: &[u8]) -> Result<(), WireError> {
    Reader::open(bytes, Kind::Stop).map(|_| ())
}

/// The Zenoh key expressions of one run, all under `rdv/<run>/`. A robot's keys hold its
/// id, so an agent declares only its own (it never subscribes to a wildcard of others').
pub mod keys {
    /// `rdv/<run>/robot/<k>/sensing`: the server puts robot `k`'s sensing (Sensing).
    pub fn sensing(run: &str, robot: u32) -> String {
        format!("rdv/{run}/robot/{robot}/sensing")
    }
    /// `rdv/<run>/robot/<k>/command`: agent `k` puts its command (Command).
    pub fn command(run: &str, robot: u32) -> String {
        format!("rdv/{run}/robot/{robot}/command")
    }
    /// `rdv/<run>/robot/<k>/config`: the server's queryable answers with the AgentConfig.
    pub fn config(run: &str, robot: u32) -> String {
        format!("rdv/{run}/robot/{robot}/config")
    }
    /// `rdv/<run>/robot/<k>/control`: the server puts Stop at the end of the run.
    pub fn control(run: &str, robot: u32) -> String {
        format!("rdv/{run}/robot/{robot}/control")
    }
    /// `rdv/<run>/robot/<k>/alive`: agent `k`'s liveliness token, declared once it is
    /// configured and listening; its loss means the agent is down.
    pub fn agent_alive(run: &str, robot: u32) -> String {
        format!("rdv/{run}/robot/{robot}/alive")
    }
    /// `rdv/<run>/robot/<k>/hello`: agent `k` puts its Hello once, before its token.
    pub fn hello(run: &str, robot: u32) -> String {
        format!("rdv/{run}/robot/{robot}/hello")
    }
    /// `rdv/<run>/server`: the server's liveliness token.
    pub fn server_alive(run: &str) -> String {
        format!("rdv/{run}/server")
    }
    /// The server's side: `rdv/<run>/robot/*/<leaf>` (commands, configs, tokens).
    pub fn every_robot(run: &str, leaf: &str) -> String {
        format!("rdv/{run}/robot/*/{leaf}")
    }
    /// The robot id in a key of the form `rdv/<run>/robot/<k>/...`.
    pub fn robot_of(key: &str) -> Option<u32> {
        let mut parts = key.split('/');
        match (parts.next(), parts.next(), parts.next()) {
            (Some("rdv"), Some(_), Some("robot")) => parts.next()?.parse().ok(),
            _ => None,
        }
    }
}

/// An agent's hello: `[version, Hello, name (64 bytes), version (32 bytes)]`.
pub fn encode_hello(h: &AgentHello) -> Vec<u8> {
    let mut out = vec![WIRE_VERSION, Kind::Hello as u8];
    for (text, len) in [
        (&h.controller, HELLO_NAME_LEN),
        (&h.version, HELLO_VERSION_LEN),
    ] {
        let text = cut(text, len).as_bytes();
        out.extend_from_slice(text);
        out.resize(out.len() + len - text.len(), 0);
    }
    out
}

pub fn decode_hello(bytes: &[u8]) -> Result<AgentHello, WireError> {
    let mut r = Reader::open(bytes, Kind::Hello)?;
    let text = |field: &'static str, raw: &[u8]| {
        let end = raw.iter().position(|&b| b == 0).unwrap_or(raw.len());
        std::str::from_utf8(&raw[..end])
            .map(str::to_string)
            .map_err(|e| WireError::Value {
                what: "Hello",
                field,
                value: e.valid_up_to() as u32,
            })
    };
    let name: [u8; HELLO_NAME_LEN] = r.take();
    let version: [u8; HELLO_VERSION_LEN] = r.take();
    Ok(AgentHello {
        controller: text("controller (UTF-8 up to byte)", &name)?,
        version: text("version (UTF-8 up to byte)", &version)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Mode;
    use proptest::prelude::*;

    /// A new field changes the struct's size: the codec's length must follow (the
    /// destructuring in each encoder refuses to compile first).
    #[test]
    fn body_lengths_are_the_struct_sizes() {
        assert_eq!(SENSING_LEN, size_of::<Sensing>());
        assert_eq!(COMMAND_LEN, size_of::<Command>());
        assert_eq!(CONFIG_LEN, size_of::<AgentConfig>());
    }

    fn finite() -> impl Strategy<Value = f64> {
        -1e6f64..1e6
    }
    fn point() -> impl Strategy<Value = Point2> {
        (finite(), finite()).prop_map(|(x, y)| Point2 { x, y })
    }
    fn points() -> impl Strategy<Value = [Point2; MAX_NEIGHBOURS]> {
        proptest::collection::vec(point(), MAX_NEIGHBOURS)
            .prop_map(|v| v.try_into().expect("MAX_NEIGHBOURS points"))
    }
    prop_compose! {
        fn sensing()(tick in any::<u64>(), t in finite(), id in any::<u32>(), has in 0u32..2,
            pos in point(), p in point(), n in point(), d in finite(), count in 0u32..9,
            res in any::<u32>(), nb in points(), nv in points()) -> Sensing {
            Sensing { tick, sim_time: t, robot_id: id, has_obstacle: has, position: pos,
                obstacle: SensedObstacle { point: p, normal: n, distance: d },
                neighbour_count: count, _reserved: res, neighbours: nb, neighbour_velocities: nv }
        }
    }
    prop_compose! {
        fn config()(id in any::<u32>(), goal in point(), k in 0usize..6, c in 0usize..3,
            g in prop::array::uniform7(finite())) -> AgentConfig {
            AgentConfig { robot_id: id, _reserved: 0, goal, params: ControllerParams {
                kind: ControllerKind::ALL[k], circulation: Circulation::ALL[c], k_gtg: g[0],
                lambda_ob: g[1], k_fw: g[2], safe_distance: g[3], max_speed: g[4], gamma: g[5],
                barrier_distance: g[6] } }
        }
    }

    proptest! {
        #[test]
        fn sensing_round_trips(s in sensing()) {
            let mut buf = Vec::new();
            encode_sensing(&s, &mut buf);
            prop_assert_eq!(buf.len(), HEADER_LEN + size_of::<Sensing>());
            prop_assert_eq!(decode_sensing(&buf), Ok(s));
        }

        #[test]
        fn command_round_trips(id in any::<u32>(), mode in any::<u32>(), tick in any::<u64>(),
                               v in point()) {
            let c = Command { robot_id: id, mode, tick, velocity: v };
            let mut buf = Vec::new();
            encode_command(&c, &mut buf);
            prop_assert_eq!(decode_command(&buf), Ok(c));
        }

        #[test]
        fn config_round_trips(c in config()) {
            let mut buf = Vec::new();
            encode_config(&c, &mut buf);
            prop_assert_eq!(decode_config(&buf), Ok(c));
        }

        /// Any truncation or extension is refused, never misread.
        #[test]
        fn wrong_lengths_are_refused(s in sensing(), cut in 0usize..346, extra in 1usize..8) {
            let mut buf = Vec::new();
            encode_sensing(&s, &mut buf);
            prop_assert!(decode_sensing(&buf[..cut.min(buf.len() - 1)]).is_err());
            buf.extend(std::iter::repeat_n(0u8, extra));
            prop_assert!(decode_sensing(&buf).is_err());
        }
    }

    #[test]
    fn the_bytes_are_little_endian_in_declaration_order() {
        let c = Command::new(
            0x0102_0304,
            0x1122_3344_5566_7788,
            Point2::new(1.0, -2.0),
            Mode::FollowWall,
        );
        let mut buf = Vec::new();
        encode_command(&c, &mut buf);
        assert_eq!(&buf[..2], &[WIRE_VERSION, Kind::Command as u8]);
        assert_eq!(&buf[2..6], &[4, 3, 2, 1]);
        assert_eq!(&buf[6..10], &(Mode::FollowWall as u32).to_le_bytes());
        assert_eq!(
            &buf[10..18],
            &[0x88, 0x77, 0x66, 0x55, 0x44, 0x33, 0x22, 0x11]
        );
        assert_eq!(&buf[18..26], &1.0f64.to_le_bytes());
        assert_eq!(&buf[26..34], &(-2.0f64).to_le_bytes());
    }

    #[test]
    fn another_version_is_named_in_the_error() {
        let mut buf = Vec::new();
        encode_command(&Command::default(), &mut buf);
        buf[0] = 2;
        let e = decode_command(&buf).unwrap_err();
        assert_eq!(e, WireError::Version { got: 2 });
        assert_eq!(e.to_string(), "wire version 2, this build speaks 1");
    }

    #[test]
    fn another_kind_and_bad_enums_are_refused() {
        let mut buf = Vec::new();
        encode_command(&Command::default(), &mut buf);
        assert!(matches!(
            decode_sensing(&buf),
            Err(WireError::Kind { got: 2, .. })
        ));
        assert!(matches!(
            decode_config(&[]),
            Err(WireError::Length { got: 0, .. })
        ));
        let mut cfg = Vec::new();
        let c = AgentConfig {
            robot_id: 1,
            _reserved: 0,
            goal: Point2::ZERO,
            params: ControllerParams::default(),
        };
        encode_config(&c, &mut cfg);
        cfg[HEADER_LEN + 24] = 99;
        let e = decode_config(&cfg).unwrap_err();
        assert_eq!(
            e.to_string(),
            "AgentConfig message: field params.kind has no meaning for value 99"
        );
        assert_eq!(decode_stop(&encode_stop()), Ok(()));
    }

    #[test]
    fn keys_carry_the_robot_id() {
        assert_eq!(keys::sensing("r1", 7), "rdv/r1/robot/7/sensing");
        assert_eq!(keys::robot_of(&keys::agent_alive("r1", 12)), Some(12));
        assert_eq!(keys::robot_of("rdv/r1/server"), None);
        assert_eq!(keys::every_robot("r1", "command"), "rdv/r1/robot/*/command");
    }

    #[test]
    fn a_hello_round_trips_and_long_text_is_cut_at_a_character() {
        let h = AgentHello::new(
            "myctl.py:controller",
            "rendezvous_agent 0.1.0 (Python 3.11)",
        );
        let b = encode_hello(&h);
        assert_eq!(b.len(), HEADER_LEN + 96);
        assert_eq!(&b[..2], &[WIRE_VERSION, 5]);
        assert_eq!(decode_hello(&b).unwrap(), h);
        let long = AgentHello::new(&"é".repeat(40), &"v".repeat(40));
        assert_eq!(long.controller.len(), 64);
        assert_eq!(long.version.len(), 32);
        assert_eq!(decode_hello(&encode_hello(&long)).unwrap(), long);
        let mut bad = b.clone();
        bad[2] = 0xff;
        assert!(decode_hello(&bad).is_err());
        assert!(decode_hello(&b[..50]).is_err());
    }
}
