//! Several sensors as one surface: fingertips handed over between the
//! sensors of the simulator's two-sensor array keep their touch, each
//! crossing one `start` and one `end`, with the sensors calibrated on their
//! own as `omnisurf calibrate` would.

use std::collections::BTreeMap;

use omnisurf_core::event::Phase;
use omnisurf_eval::eval_fusion::{calibrated, fused_events};
use omnisurf_sim::scenario::crossings;
use omnisurf_sim::SensorArray;

#[test]
fn a_fingertip_handed_over_between_sensors_is_one_touch() {
    let array = SensorArray::two();
    let (mut sensors, _) = calibrated(&array, 5).expect("each sensor calibrates");
    let script = crossings(&array, 6, 17);
    let (events, merged) = fused_events(&array, &script, &mut sensors).unwrap();
    assert!(merged > 0, "the overlap merged nothing");

    let mut phases: BTreeMap<u16, Vec<Phase>> = BTreeMap::new();
    let mut sensors_seen: BTreeMap<u16, std::collections::BTreeSet<u8>> = BTreeMap::new();
    for e in &events {
        if e.phase != Phase::Move {
            phases.entry(e.id).or_default().push(e.phase);
        }
        sensors_seen.entry(e.id).or_default().insert(e.sensor);
    }
    assert_eq!(phases.len(), 6, "one touch per crossing: {phases:?}");
    for (id, p) in &phases {
        assert_eq!(p, &[Phase::Start, Phase::End], "touch {id}");
        assert_eq!(
            sensors_seen[id].len(),
            2,
            "touch {id} was handed over from one sensor to the other"
        );
    }
}
