use super::can::*;
use super::*;
use proptest::prelude::*;

fn phase() -> impl Strategy<Value = Phase> {
    prop_oneof![
        Just(Phase::Start),
        Just(Phase::Move),
        Just(Phase::End),
        Just(Phase::Cancel)
    ]
}

fn health() -> impl Strategy<Value = Health> {
    prop_oneof![Just(Health::Ok), Just(Health::Lost), Just(Health::Ended)]
}

fn touch() -> impl Strategy<Value = Touch> {
    (
        any::<u32>(),
        any::<u16>(),
        any::<u8>(),
        phase(),
        any::<[i32; 4]>(),
        any::<i16>(),
        any::<u8>(),
    )
        .prop_map(|(frame, id, sensor, phase, p, height, fingers)| Touch {
            frame,
            id,
            sensor,
            phase,
            u: p[0],
            v: p[1],
            x: p[2],
            y: p[3],
            height,
            fingers,
        })
}

fn gesture() -> impl Strategy<Value = Gesture> {
    (
        any::<u32>(),
        any::<u16>(),
        any::<[u8; 3]>(),
        any::<u16>(),
        any::<[i32; 4]>(),
    )
        .prop_map(|(frame, id, b, command, p)| Gesture {
            frame,
            id,
            gesture: b[0],
            fingers: b[1],
            command,
            sensor: b[2],
            u: p[0],
            v: p[1],
            x: p[2],
            y: p[3],
        })
}

fn heartbeat() -> impl Strategy<Value = Heartbeat> {
    (
        any::<u32>(),
        any::<u8>(),
        health(),
        any::<u16>(),
        any::<[u32; 5]>(),
        any::<u16>(),
        any::<u16>(),
    )
        .prop_map(
            |(frame, sensor, health, fps_centi, c, touches, interval_ms)| Heartbeat {
                frame,
                sensor,
                health,
                fps_centi,
                calibration_id: c[0],
                frames_dropped: c[1],
                points_dropped: c[2],
                events_dropped: c[3],
                sink_dropped: c[4],
                touches,
                interval_ms,
            },
        )
}

pub(crate) fn repr() -> impl Strategy<Value = Repr> {
    (
        any::<u32>(),
        any::<u64>(),
        prop_oneof![
            touch().prop_map(Message::Touch),
            gesture().prop_map(Message::Gesture),
            heartbeat().prop_map(Message::Heartbeat)
        ],
    )
        .prop_map(|(seq, t_us, message)| Repr { seq, t_us, message })
}

fn can_message() -> impl Strategy<Value = CanMessage> {
    prop_oneof![
        (
            health(),
            0u8..4,
            0u8..16,
            any::<u16>(),
            any::<u16>(),
            any::<u8>()
        )
            .prop_map(
                |(health, sensor, touches, fps_centi, calibration_id, interval_10ms)| {
                    CanMessage::Heartbeat(CanHeartbeat {
                        health,
                        sensor,
                        touches,
                        fps_centi,
                        calibration_id,
                        interval_10ms,
                    })
                }
            ),
        (
            any::<u8>(),
            phase(),
            0u8..8,
            0u8..8,
            any::<u16>(),
            any::<u16>()
        )
            .prop_map(
                |(id, phase, fingers, sensor, u, v)| CanMessage::Touch(CanTouch {
                    id,
                    phase,
                    fingers,
                    sensor,
                    u,
                    v
                })
            ),
        (any::<u8>(), any::<i16>(), any::<i16>(), any::<i8>()).prop_map(|(id, x, y, height)| {
            CanMessage::TouchSurface(CanTouchSurface { id, x, y, height })
        }),
        (0u16..4096, any::<u16>(), 0u16..4096, any::<u8>()).prop_map(
            |(frames, points, events, sink)| CanMessage::Drops(CanDrops {
                frames,
                points,
                events,
                sink
            })
        ),
        (any::<u8>(), 0u8..16, 0u8..16, any::<u16>(), any::<u8>()).prop_map(
            |(gesture, fingers, sensor, command, id)| CanMessage::Gesture(CanGesture {
                gesture,
                fingers,
                sensor,
                command,
                id
            })
        ),
    ]
}

fn sample_touch() -> Repr {
    Repr {
        seq: 0x0102_0304,
        t_us: 0x1122_3344_5566_7788,
        message: Message::Touch(Touch {
            frame: 7,
            id: 3,
            sensor: 0,
            phase: Phase::Start,
            u: 412 * 16 + 8,
            v: 96 * 16,
            x: 12345,
            y: -6789,
            height: 150,
            fingers: 1,
        }),
    }
}

#[test]
fn touch_layout_is_the_documented_one() {
    let r = sample_touch();
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    let b = r.emit_into(&mut buf).unwrap();
    assert_eq!(b.len(), 46);
    assert_eq!(
        &b[..16],
        &[1, 1, 28, 0, 4, 3, 2, 1, 0x88, 0x77, 0x66, 0x55, 0x44, 0x33, 0x22, 0x11]
    );
    assert_eq!(&b[16..24], &[7, 0, 0, 0, 3, 0, 0, 0]);
    assert_eq!(&b[24..28], &(412i32 * 16 + 8).to_le_bytes());
    assert_eq!(&b[40..43], &[150, 0, 1]);
    assert_eq!(b[43], 0);
    let crc = CRC16.checksum(&b[..44]);
    assert_eq!(&b[44..], &crc.to_le_bytes());
    // The catalogue check value of CRC-16/IBM-3740.
    assert_eq!(CRC16.checksum(b"123456789"), 0x29B1);
    assert_eq!(CRC8.checksum(b"123456789"), 0x4B);
}

#[test]
fn errors_are_specific() {
    let r = sample_touch();
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    let n = r.buffer_len();
    r.emit_into(&mut buf).unwrap();
    assert_eq!(Repr::parse_bytes(&buf[..n - 1]), Err(WireError::Truncated));
    assert_eq!(
        Repr::parse_bytes(&buf[..n + 1]),
        Err(WireError::TrailingBytes)
    );
    let mut bad = buf;
    bad[20] ^= 0x40;
    assert_eq!(Repr::parse_bytes(&bad[..n]), Err(WireError::BadCrc));
    let mut v2 = buf;
    v2[0] = 2;
    assert_eq!(Repr::parse_bytes(&v2[..n]), Err(WireError::BadVersion(2)));
    let mut k = buf;
    k[1] = 9;
    Packet::new_unchecked(&mut k[..n]).fill_crc();
    assert_eq!(Repr::parse_bytes(&k[..n]), Err(WireError::UnknownKind(9)));
    let mut ph = buf;
    ph[16 + 7] = 4;
    Packet::new_unchecked(&mut ph[..n]).fill_crc();
    assert_eq!(Repr::parse_bytes(&ph[..n]), Err(WireError::BadField));
    // An unchecked short packet reads zeros instead of panicking.
    let p = Packet::new_unchecked(&buf[..3]);
    assert_eq!((p.seq(), p.timestamp(), p.payload().len()), (0, 0, 0));
}

#[test]
fn fixed_point_rounds_and_saturates() {
    let e = TouchEvent {
        frame: 1,
        t_us: 2,
        sensor: 0,
        id: 9,
        phase: Phase::Move,
        u: 412.53,
        v: f32::NAN,
        x_mm: 1e12,
        y_mm: -1e12,
        height_mm: 400.0,
    };
    let t = Touch::from_event(&e, 300);
    assert_eq!(
        (t.u, t.v, t.x, t.y, t.height, t.fingers),
        (6600, 0, i32::MAX, i32::MIN, i16::MAX, 255)
    );
    let c = CanTouch::from_event(&e, 9);
    assert_eq!((c.u, c.v, c.fingers), (3300, 0, 7));
}

#[test]
fn stream_checker_sees_gaps_repeats_and_stale_heartbeats() {
    let mut c = StreamChecker::new();
    let mut r = sample_touch();
    r.seq = 10;
    assert_eq!(c.check(&r), SeqCheck::First);
    r.seq = 11;
    assert_eq!(c.check(&r), SeqCheck::InOrder);
    assert_eq!(c.check(&r), SeqCheck::Repeated);
    r.seq = 15;
    assert_eq!(c.check(&r), SeqCheck::Gap(3));
    r.seq = 2;
    assert_eq!(c.check(&r), SeqCheck::Backwards);
    r.seq = u32::MAX;
    c.check(&r);
    r.seq = 0;
    assert_eq!(c.check(&r), SeqCheck::InOrder);
    let hb = Repr {
        seq: 1,
        t_us: 1_000_000,
        message: Message::Heartbeat(Heartbeat {
            frame: 0,
            sensor: 0,
            health: Health::Ok,
            fps_centi: 3000,
            calibration_id: 0,
            frames_dropped: 0,
            points_dropped: 0,
            events_dropped: 0,
            sink_dropped: 0,
            touches: 0,
            interval_ms: 100,
        }),
    };
    assert!(!c.heartbeat_stale(5_000_000));
    c.check(&hb);
    assert!(!c.heartbeat_stale(1_200_000));
    assert!(c.heartbeat_stale(1_200_001));
}

#[test]
fn can_ids_and_config() {
    assert!(CanConfig::new_checked(0x7FB, false).is_ok());
    assert_eq!(
        CanConfig::new_checked(0x7FC, false),
        Err(CanError::BadBaseId)
    );
    assert!(CanConfig::new_checked(0x1FFF_FFFB, true).is_ok());
    assert_eq!(
        CanConfig::new_checked(0x1FFF_FFFC, true),
        Err(CanError::BadBaseId)
    );
    let cfg = CanConfig::default();
    assert_eq!(cfg.id(CanKind::Touch), CanId::Standard(0x301));
    assert_eq!(cfg.kind_of(CanId::Standard(0x304)), Some(CanKind::Gesture));
    assert_eq!(cfg.kind_of(CanId::Standard(0x305)), None);
    assert_eq!(cfg.kind_of(CanId::Extended(0x301)), None);
    assert_eq!(cfg.kind_of(CanId::Standard(0x2FF)), None);
    // Signals of one message never overlap and all fit in 8 bytes.
    for k in CanKind::ALL {
        let mut used = 0u64;
        for s in SIGNALS.iter().filter(|s| s.message == k) {
            let m = ((1u128 << s.len) - 1) as u64;
            assert!(u32::from(s.start) + u32::from(s.len) <= 64, "{}", s.name);
            assert_eq!(used & (m << s.start), 0, "{} overlaps", s.name);
            used |= m << s.start;
        }
    }
}

#[test]
fn can_checker_detects_lost_repeated_corrupt() {
    let cfg = CanConfig::new_checked(0x1800_0000, true).unwrap();
    let mut enc = Encoder::new(cfg);
    let mut chk = Checker::new(cfg);
    let msg = CanMessage::Touch(CanTouch {
        id: 1,
        phase: Phase::Move,
        fingers: 1,
        sensor: 0,
        u: 800,
        v: 400,
    });
    let f0 = enc.encode(&msg);
    assert_eq!(f0.id, CanId::Extended(0x1800_0001));
    assert_eq!(chk.check(&f0).unwrap().1, AliveCheck::First);
    let f1 = enc.encode(&msg);
    assert_eq!(chk.check(&f1).unwrap().1, AliveCheck::InOrder);
    assert_eq!(chk.check(&f1).unwrap().1, AliveCheck::Repeated);
    let _ = enc.encode(&msg);
    let _ = enc.encode(&msg);
    let f4 = enc.encode(&msg);
    assert_eq!(chk.check(&f4).unwrap(), (msg, AliveCheck::Lost(2)));
    for bit in 0..64 {
        let mut bad = f4;
        bad.data[bit / 8] ^= 1 << (bit % 8);
        assert_eq!(chk.check(&bad), Err(CanError::BadCrc), "bit {bit}");
    }
    // The same data on another message's identifier fails its CRC.
    let moved = CanFrame {
        id: CanId::Extended(0x1800_0003),
        data: f4.data,
    };
    assert_eq!(chk.check(&moved), Err(CanError::BadCrc));
    // Counters wrap modulo 16.
    for _ in 0..20 {
        let f = enc.encode(&msg);
        assert_eq!(chk.check(&f).unwrap().1, AliveCheck::InOrder);
    }
}

#[test]
fn can_signal_sign_extension() {
    let mut d = [0u8; 8];
    surface::X.set(&mut d, (-5i16) as u16 as u64);
    assert_eq!(surface::X.get_signed(&d), -5);
    assert!((surface::X.physical(&d) + 0.5).abs() < 1e-6);
    surface::HEIGHT.set(&mut d, (-128i8) as u8 as u64);
    assert_eq!(surface::HEIGHT.get_signed(&d), -128);
    assert_eq!(surface::X.get_signed(&d), -5);
}

proptest! {
    #[test]
    fn repr_roundtrip(r in repr()) {
        let mut buf = [0u8; MAX_MESSAGE_LEN];
        let b = r.emit_into(&mut buf).unwrap();
        prop_assert_eq!(b.len(), r.buffer_len());
        prop_assert_eq!(Repr::parse_bytes(b), Ok(r));
        let mut frame = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&r, &mut frame).unwrap();
        prop_assert!(!frame[..n - 1].contains(&0));
        prop_assert_eq!(frame[n - 1], 0);
        prop_assert_eq!(decode_frame(&frame[..n]), Ok(r));
    }

    #[test]
    fn parse_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..80)) {
        let _ = Repr::parse_bytes(&bytes);
        let _ = decode_frame(&bytes);
        let p = Packet::new_unchecked(&bytes[..]);
        let _ = (p.version(), p.kind(), p.seq(), p.timestamp(), p.payload(), p.crc(), p.verify_crc());
    }

    #[test]
    fn parse_of_valid_header_with_noise_never_panics(r in repr(), flip in 0usize..46*8) {
        let mut buf = [0u8; MAX_MESSAGE_LEN];
        let n = r.emit_into(&mut buf).unwrap().len();
        buf[(flip / 8) % n] ^= 1 << (flip % 8);
        // One flipped bit is always caught (CRC-16 detects all 1-bit errors).
        prop_assert!(Repr::parse_bytes(&buf[..n]).is_err());
    }

    #[test]
    fn can_roundtrip(m in can_message(), alive in 0u8..16, base in 0u32..0x7FB) {
        let cfg = CanConfig::new_checked(base, false).unwrap();
        let f = m.emit(&cfg, alive);
        prop_assert_eq!(CanMessage::parse(&cfg, &f), Ok((m, alive)));
    }

    #[test]
    fn can_parse_never_panics(data in any::<[u8; 8]>(), id in any::<u32>(), ext in any::<bool>()) {
        let cfg = CanConfig::default();
        let id = if ext { CanId::Extended(id & 0x1FFF_FFFF) } else { CanId::Standard((id & 0x7FF) as u16) };
        let mut chk = Checker::new(cfg);
        let _ = chk.check(&CanFrame { id, data });
    }
}
