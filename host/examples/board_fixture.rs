use omnisurf::scenarios;
use omnisurf_core::event::TouchEvent;
use omnisurf_core::frame::DepthFrame;
fn main() {
    let (pipeline, _) = omnisurf::eval::calibrated("wall", 7).unwrap();
    let calib = pipeline.detector().calibration().clone();
    println!("{calib:?}");
    let zone = pipeline.detector().zone().clone();
    let h = calib.intrinsics.height;
    let (mut lo, mut hi) = (u16::MAX, 0);
    for level in 0..zone.spec().rows {
        for (row, _, _) in zone.runs(level, h) {
            lo = lo.min(row);
            hi = hi.max(row);
        }
    }
    println!("rows {lo}..={hi}");
    let mut s = scenarios::lateral("demo", 7, 0.0).unwrap();
    let cam = s.frames.camera().clone();
    println!("frames {} unit {}", s.frames.len(), cam.depth_unit_mm);
    let mut p = Box::new(pipeline.clone());
    let mut buf = Vec::new();
    let w = usize::from(cam.intrinsics.width);
    for i in 0..s.frames.len() {
        let info = s.frames.read(i, &mut buf).unwrap();
        let zr = &buf[usize::from(lo) * w..(usize::from(hi) + 1) * w];
        {
            use std::io::Write;
            let mut f = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open("/tmp/zone.raw")
                .unwrap();
            for v in zr {
                f.write_all(&v.to_le_bytes()).unwrap();
            }
        }
        let zeros = zr.iter().filter(|&&v| v == 0).count();
        let inr = zr.iter().filter(|&&v| v >= 600 && v <= 1900).count();
        let runs = zr.windows(2).filter(|x| x[0] != x[1]).count();
        let f = DepthFrame::new_checked(
            &buf,
            cam.intrinsics.width,
            cam.intrinsics.height,
            w,
            cam.depth_unit_mm,
        )
        .unwrap();
        let mut ev: heapless::Vec<TouchEvent, 32> = heapless::Vec::new();
        let st = p.process(&f, info, &mut ev).unwrap();
        println!(
            "{i} zeros {zeros} inrange {inr} changes {runs} kept {} blobs {} ev {:?}",
            st.points_kept,
            st.blobs_found,
            ev.iter().map(|e| (e.id, e.phase)).collect::<Vec<_>>()
        );
    }
}
