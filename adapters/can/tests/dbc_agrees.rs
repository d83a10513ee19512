//! docs/omnisurf.dbc and the code's CAN mapping agree: every message
//! (identifier, name, length) and every signal (start bit, length, byte
//! order, sign, factor, offset, unit). The DBC is read by a small parser
//! written here from the DBC format.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::collections::BTreeMap;

use omnisurf_core::wire::can::{CanConfig, CanKind, SIGNALS};

#[derive(Debug)]
struct DbcSignal {
    start: u8,
    len: u8,
    little_endian: bool,
    signed: bool,
    factor: f64,
    offset: f64,
    unit: String,
}

#[derive(Debug)]
struct DbcMessage {
    id: u32,
    dlc: u8,
    signals: BTreeMap<String, DbcSignal>,
}

fn parse_dbc(text: &str) -> BTreeMap<String, DbcMessage> {
    let mut msgs: BTreeMap<String, DbcMessage> = BTreeMap::new();
    let mut current: Option<String> = None;
    for line in text.lines() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix("BO_ ") {
            // BO_ 769 OmniTouch: 8 OMNISURF
            let mut it = rest.split_whitespace();
            let id: u32 = it.next().unwrap().parse().unwrap();
            let name = it.next().unwrap().trim_end_matches(':').to_owned();
            let dlc: u8 = it.next().unwrap().parse().unwrap();
            msgs.insert(
                name.clone(),
                DbcMessage {
                    id,
                    dlc,
                    signals: BTreeMap::new(),
                },
            );
            current = Some(name);
        } else if let Some(rest) = t.strip_prefix("SG_ ") {
            // SG_ U : 16|16@1+ (0.125,0) [0|8191.875] "px" ROBOT
            let (name, rest) = rest.split_once(" : ").unwrap();
            let mut it = rest.split_whitespace();
            let layout = it.next().unwrap();
            let (start, rest) = layout.split_once('|').unwrap();
            let (len, order) = rest.split_once('@').unwrap();
            let scale = it.next().unwrap().trim_matches(['(', ')']);
            let (factor, offset) = scale.split_once(',').unwrap();
            let _range = it.next().unwrap();
            let unit = it.next().unwrap().trim_matches('"').to_owned();
            let sig = DbcSignal {
                start: start.parse().unwrap(),
                len: len.parse().unwrap(),
                little_endian: order.starts_with('1'),
                signed: order.ends_with('-'),
                factor: factor.parse().unwrap(),
                offset: offset.parse().unwrap(),
                unit,
            };
            let m = msgs.get_mut(current.as_ref().unwrap()).unwrap();
            assert!(
                m.signals.insert(name.trim().to_owned(), sig).is_none(),
                "duplicate {name}"
            );
        } else if t.is_empty() {
            current = None;
        }
    }
    msgs
}

#[test]
fn dbc_matches_the_code() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/omnisurf.dbc");
    let dbc = parse_dbc(&std::fs::read_to_string(path).unwrap());
    let cfg = CanConfig::default();
    assert_eq!(dbc.len(), CanKind::ALL.len(), "messages in the DBC");
    for kind in CanKind::ALL {
        let m = dbc
            .get(kind.dbc_name())
            .unwrap_or_else(|| panic!("{} missing", kind.dbc_name()));
        assert_eq!(m.id, cfg.id(kind).raw(), "{}", kind.dbc_name());
        assert_eq!(m.dlc, 8);
        let ours: Vec<_> = SIGNALS.iter().filter(|s| s.message == kind).collect();
        assert_eq!(
            m.signals.len(),
            ours.len(),
            "signals of {}",
            kind.dbc_name()
        );
        for s in ours {
            let d = m
                .signals
                .get(s.name)
                .unwrap_or_else(|| panic!("{} missing from DBC", s.name));
            assert_eq!((d.start, d.len), (s.start, s.len), "{}", s.name);
            assert!(d.little_endian, "{} must be Intel byte order", s.name);
            assert_eq!(d.signed, s.signed, "{}", s.name);
            assert!(
                (d.factor - f64::from(s.factor)).abs() < 1e-7,
                "{} factor",
                s.name
            );
            assert!(
                (d.offset - f64::from(s.offset)).abs() < 1e-7,
                "{} offset",
                s.name
            );
            assert_eq!(d.unit, s.unit, "{} unit", s.name);
        }
    }
    // Alive counter and CRC sit in the same place in every message.
    for kind in CanKind::ALL {
        let m = &dbc[kind.dbc_name()];
        let alive = m
            .signals
            .values()
            .filter(|s| (s.start, s.len) == (48, 4))
            .count();
        let crc = m
            .signals
            .values()
            .filter(|s| (s.start, s.len) == (56, 8))
            .count();
        assert_eq!((alive, crc), (1, 1), "{}", kind.dbc_name());
    }
}
