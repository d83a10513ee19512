//! The touches on the calibration targets, for both methods: which
//! contact in each held frame is the user's fingertip, where it was over the
//! hold, and the homography from those places to the targets, checked
//! before anything is written.
//!
//! A hold is several frames of one finger resting on one target. Noise
//! specks, the other fingers, a thumb or a fist may show contacts too, but
//! only the fingertip stays at one place in most frames of the hold, so the
//! place with most frames of support is taken.

use std::fmt;

use nalgebra::{Matrix3, RealField, SVector, Vector2};
use omnisurf_core::geometry::{Homography, Polygon};
use omnisurf_replay::Target;

use crate::error::{fail, CalibrateError};
use crate::fit;
use crate::fit::median;

/// The contacts one frame of a hold showed: each one's place (surface
/// frame, mm) and the method's value (surface: d*, lateral: bottom height).
pub type FrameContacts = Vec<(Vector2<f32>, f32)>;
/// A target's hold: the contacts of each of its frames.
pub type Hold = Vec<FrameContacts>;

/// σ of a normal spread over its median absolute deviation.
pub(crate) const MAD_TO_SIGMA: f32 = 1.4826;
/// Contacts within this distance of each other (mm) are one place.
const SAME_PLACE_MM: f32 = 15.0;
/// A place needs contacts in this share of the hold's frames at least.
const MIN_SUPPORT: f32 = 0.5;
/// Fewest targets H is fitted from: one more than the four that fix it
/// exactly, so that every fit is checked by a target it did not need.
const MIN_TARGETS: usize = 5;
/// How far from its target (mm on the surface) a touch may be, at least,
/// whatever its spread: a finger's own width, where a user aims.
const MIN_AIM_ERROR_MM: f32 = 12.0;
/// ... and in spreads of the touch's contact over its hold.
const AIM_SPREADS: f32 = 4.0;
/// H's scale at a touch may differ from the overall scale by this factor
/// (perspective across a surface seen at a slant), not more.
const MAX_SCALE_RATIO: f64 = 4.0;
/// Most touches whose every four are tried for the consensus of H
/// (35,960 fits of four touches at 32, well under a second).
const MAX_CONSENSUS_TARGETS: usize = 32;
/// Refits of the consensus set to itself, at most.
const CONSENSUS_ROUNDS: usize = 8;
/// A touch this much higher (mm) than the lowest quarter of the targets'
/// touches is the hand above a fingertip the camera cannot see (a fist's
/// knuckles), not the tip: resting fingertips differ by a few mm across a
/// surface, a fist stands a finger's length above its tip.
const ABOVE_TIPS_MM: f32 = 15.0;

/// What was seen of one target's touch.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetTouch {
    /// The target as given.
    pub target: Target,
    /// Frames of the hold that were read.
    pub frames: usize,
    /// Frames in which the touch was seen at its place.
    pub seen: usize,
    /// The place: median contact, surface frame, mm.
    pub contact: Option<Vector2<f32>>,
    /// RMS distance of the contacts from the place, mm.
    pub spread_mm: f32,
    /// The method's measurement of the touch (surface: d*, lateral: the
    /// blob's bottom height), median over the place's contacts, mm.
    pub value_mm: f32,
    /// Spread of the place's per-frame measurements about `value_mm`: σ
    /// from their median absolute deviation (the frames of the finger
    /// coming down and lifting do not count).
    pub value_spread_mm: f32,
    /// Distance of H(contact) from the target, display units (after the fit).
    pub residual: Option<f32>,
    /// Left out of H: the touch disagrees with the others.
    pub outlier: bool,
    /// Left out of H: seen [`ABOVE_TIPS_MM`] higher than the other touches.
    pub above_tips: bool,
}

impl TargetTouch {
    /// Whether H was fitted to this touch: seen, and neither an outlier
    /// nor above the tips.
    pub fn kept(&self) -> bool {
        self.contact.is_some() && !self.outlier && !self.above_tips
    }

    /// The place of one target's touch from the contacts of its held
    /// frames, one list per frame (contact, value). Contacts within
    /// [`SAME_PLACE_MM`] of a place in `fixed` (things seen while nothing
    /// touched, such as an object lying on the surface) are not touches.
    pub fn from_frames(
        target: Target,
        per_frame: &[FrameContacts],
        fixed: &[Vector2<f32>],
    ) -> Self {
        let moving = |p: &Vector2<f32>| fixed.iter().all(|q| (p - q).norm() > SAME_PLACE_MM);
        let all: Vec<(usize, Vector2<f32>, f32)> = per_frame
            .iter()
            .enumerate()
            .flat_map(|(i, c)| c.iter().map(move |&(p, v)| (i, p, v)))
            .filter(|(_, p, _)| moving(p))
            .collect();
        // Frames with a contact within SAME_PLACE_MM, and their median value.
        let support = |p: Vector2<f32>| {
            let near: Vec<(usize, f32)> = all
                .iter()
                .filter(|(_, q, _)| (q - p).norm() <= SAME_PLACE_MM)
                .map(|&(i, _, v)| (i, v))
                .collect();
            let mut frames: Vec<usize> = near.iter().map(|(i, _)| *i).collect();
            frames.dedup();
            let mut values: Vec<f32> = near.iter().map(|(_, v)| *v).collect();
            (frames.len(), median(&mut values).unwrap_or(f32::MAX))
        };
        // Of the places held through most of the hold, the lowest: the
        // fingertip resting on the target, not a knuckle of the fist above
        // it; if none is held that long, the best held (to report).
        let needed = (MIN_SUPPORT * per_frame.len() as f32).ceil() as usize;
        let places: Vec<(usize, f32, Vector2<f32>)> = all
            .iter()
            .map(|&(_, p, _)| {
                let (n, v) = support(p);
                (n, v, p)
            })
            .collect();
        let best = places
            .iter()
            .filter(|(n, _, _)| *n >= needed.max(1))
            .min_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
            .or_else(|| places.iter().max_by_key(|(n, _, _)| *n))
            .copied();
        let mut touch = Self {
            target,
            frames: per_frame.len(),
            seen: 0,
            contact: None,
            spread_mm: 0.0,
            value_mm: 0.0,
            value_spread_mm: 0.0,
            residual: None,
            outlier: false,
            above_tips: false,
        };
        let Some((seen, _, centre)) = best else {
            return touch;
        };
        touch.seen = seen;
        if (seen as f32) < MIN_SUPPORT * per_frame.len() as f32 {
            return touch;
        }
        // Per frame, the contact nearest the centre.
        let near: Vec<(Vector2<f32>, f32)> = per_frame
            .iter()
            .filter_map(|c| {
                c.iter()
                    .filter(|(q, _)| (q - centre).norm() <= SAME_PLACE_MM)
                    .min_by(|a, b| (a.0 - centre).norm().total_cmp(&(b.0 - centre).norm()))
                    .copied()
            })
            .collect();
        let mut xs: Vec<f32> = near.iter().map(|(p, _)| p.x).collect();
        let mut ys: Vec<f32> = near.iter().map(|(p, _)| p.y).collect();
        let mut vs: Vec<f32> = near.iter().map(|(_, v)| *v).collect();
        if let (Some(x), Some(y), Some(v)) = (median(&mut xs), median(&mut ys), median(&mut vs)) {
            let c = Vector2::new(x, y);
            let ms = near
                .iter()
                .map(|(p, _)| (p - c).norm_squared())
                .sum::<f32>()
                / near.len() as f32;
            let mut dev: Vec<f32> = near.iter().map(|(_, w)| (w - v).abs()).collect();
            touch.contact = Some(c);
            touch.spread_mm = ms.sqrt();
            touch.value_mm = v;
            touch.value_spread_mm = MAD_TO_SIGMA * median(&mut dev).unwrap_or(0.0);
        }
        touch
    }

    /// Places seen in the holds of many targets: a thing lying on the
    /// surface, not a finger, which touches one target at a time. A place
    /// counts when it is seen in at least a third of the holds (and three).
    pub fn fixed_places(holds: &[Hold]) -> Vec<Vector2<f32>> {
        let places: Vec<Vec<Vector2<f32>>> = holds
            .iter()
            .map(|frames| frames.iter().flatten().map(|(q, _)| *q).collect())
            .collect();
        places_seen_in(&places, SAME_PLACE_MM, (holds.len() / 3).max(3))
    }

    /// The target as a display point.
    pub(crate) fn uv(&self) -> Vector2<f64> {
        Vector2::new(f64::from(self.target.u), f64::from(self.target.v))
    }
}

impl fmt::Display for TargetTouch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let t = &self.target;
        write!(
            f,
            "target ({:.1}, {:.1}), frames {}-{}: ",
            t.u, t.v, t.frame_start, t.frame_end
        )?;
        match self.contact {
            None if self.seen == 0 => write!(f, "no fingertip seen in {} frames", self.frames),
            None => write!(
                f,
                "not seen: the fingertip stayed at one place in {} of {} frames",
                self.seen, self.frames
            ),
            Some(c) => {
                write!(
                    f,
                    "touch at ({:.1}, {:.1}) mm in {} of {} frames, spread {:.1} mm, height {:.1} mm",
                    c.x, c.y, self.seen, self.frames, self.spread_mm, self.value_mm
                )?;
                if let Some(r) = self.residual {
                    write!(f, ", H residual {r:.2}")?;
                }
                if self.outlier {
                    write!(f, " (left out: disagrees with the others)")?;
                }
                if self.above_tips {
                    write!(
                        f,
                        " (left out: far above the other touches, the hand with its fingertip \
                         hidden from the camera)"
                    )?;
                }
                Ok(())
            }
        }
    }
}

/// The targets' touches, one line each.
pub struct TouchList<'a>(pub &'a [TargetTouch]);

impl fmt::Display for TouchList<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, t) in self.0.iter().enumerate() {
            write!(f, "\n  {}. {t}", i + 1)?;
        }
        Ok(())
    }
}

/// The targets' touches found in their holds (per target, per frame of its
/// hold, the contacts seen: place and the method's value), with `fixed`
/// places and those seen in many holds left out, and H fitted to them.
pub fn fit_targets(
    targets: &[Target],
    holds: &[Hold],
    mut fixed: Vec<Vector2<f32>>,
) -> Result<TargetFit, CalibrateError> {
    fixed.extend(TargetTouch::fixed_places(holds));
    let mut touches: Vec<TargetTouch> = targets
        .iter()
        .zip(holds)
        .map(|(t, hold)| TargetTouch::from_frames(*t, hold, &fixed))
        .collect();
    mark_above_tips(&mut touches);
    let (homography, rms) = fit_homography(&mut touches)?;
    Ok(TargetFit {
        touches,
        homography,
        rms,
        fixed,
    })
}

/// Marks the touches seen [`ABOVE_TIPS_MM`] above the lowest quarter of
/// them.
fn mark_above_tips(touches: &mut [TargetTouch]) {
    let mut values: Vec<f32> = touches
        .iter()
        .filter(|t| t.contact.is_some())
        .map(|t| t.value_mm)
        .collect();
    values.sort_by(f32::total_cmp);
    let Some(&low) = values.get(values.len() / 4) else {
        return;
    };
    for t in touches.iter_mut().filter(|t| t.contact.is_some()) {
        t.above_tips = t.value_mm > low + ABOVE_TIPS_MM;
    }
}

/// The touches and the homography fitted to them.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetFit {
    /// Every target's touch, with its residual and whether H left it out.
    pub touches: Vec<TargetTouch>,
    /// H, surface mm to display units.
    pub homography: Matrix3<f64>,
    /// RMS residual of the touches kept, display units.
    pub rms: f64,
    /// The places of things lying on the surface, no touches (given, and
    /// seen in many holds).
    pub fixed: Vec<Vector2<f32>>,
}

impl TargetFit {
    /// The touches H was fitted to.
    pub fn kept(&self) -> impl Iterator<Item = &TargetTouch> + '_ {
        self.touches.iter().filter(|t| t.kept())
    }
}

/// H from the touches that were seen to their targets, by DLT; a touch
/// further from its target than the bound is left out while more than
/// [`MIN_TARGETS`] remain, and if any kept one still is, the calibration is
/// refused. The bound is per touch, in display units: display units per mm
/// over the targets times the larger of [`MIN_AIM_ERROR_MM`] and
/// [`AIM_SPREADS`] spreads. Returns H and its RMS residual; the touches get
/// their residuals and outlier marks.
fn fit_homography(touches: &mut [TargetTouch]) -> Result<(Matrix3<f64>, f64), CalibrateError> {
    let seen: Vec<usize> = (0..touches.len())
        .filter(|&i| touches[i].contact.is_some() && !touches[i].above_tips)
        .collect();
    if seen.len() < MIN_TARGETS {
        return Err(fail("targets")(format!(
            "{} of {} targets' touches were seen, {MIN_TARGETS} are needed for H:{}",
            seen.len(),
            touches.len(),
            TouchList(touches)
        )));
    }
    let mut kept = consensus(touches, &seen);
    loop {
        let src: Vec<Vector2<f64>> = kept.iter().map(|&i| contact64(&touches[i])).collect();
        let dst: Vec<Vector2<f64>> = kept.iter().map(|&i| touches[i].uv()).collect();
        let (h, rms) = fit::fit_homography(&src, &dst)
            .map_err(|e| fail("homography")(format!("{e}; the touches:{}", TouchList(touches))))?;
        let scale = global_scale(&src, &dst);
        let mut worst: Option<(usize, f32)> = None;
        for &i in &seen {
            let t = &mut touches[i];
            let r = residual(&h, t);
            t.residual = r;
            t.outlier = !kept.contains(&i);
            let over = match (r, bound(&h, t, scale)) {
                (Some(r), Some(b)) => r / b,
                _ => f32::INFINITY,
            };
            if kept.contains(&i) && over > 1.0 && worst.is_none_or(|(_, w)| over > w) {
                worst = Some((i, over));
            }
        }
        match worst {
            None => return Ok((h, rms)),
            Some((i, _)) if kept.len() > MIN_TARGETS => kept.retain(|&k| k != i),
            Some(_) => {
                return Err(fail("homography")(format!(
                    "the touches do not agree with the targets: with {} targets left, some lie \
                     further from their targets than a finger's width or {AIM_SPREADS} spreads \
                     of their touch (check the targets CSV's frames and coordinates, and that \
                     one finger touched each target):{}",
                    kept.len(),
                    TouchList(touches)
                )))
            }
        }
    }
}

/// The largest set of the `seen` touches that one H explains, each within
/// its bound: every four of them give an exact H, the one under which most
/// touches lie within their bounds wins (ties: the smaller sum of squared
/// residual over bound), and its set is refitted until it stays the same.
/// Dropping the worst touch of a fit to all of them, alone, can keep a
/// touch far off its target whose pull on eight parameters from few touches
/// makes good ones look worse (seen: one touch 116 mm off among nine left
/// three good ones out and kept itself). All of `seen` when no four explain
/// [`MIN_TARGETS`] or there are too many for every four to be tried.
fn consensus(touches: &[TargetTouch], seen: &[usize]) -> Vec<usize> {
    let n = seen.len();
    if !(MIN_TARGETS..=MAX_CONSENSUS_TARGETS).contains(&n) {
        return seen.to_vec();
    }
    let src: Vec<Vector2<f64>> = seen.iter().map(|&i| contact64(&touches[i])).collect();
    let dst: Vec<Vector2<f64>> = seen.iter().map(|&i| touches[i].uv()).collect();
    let scale = global_scale(&src, &dst);
    let inliers = |h: &Matrix3<f64>| {
        let mut set = Vec::new();
        let mut cost = 0.0f64;
        for &i in seen {
            let t = &touches[i];
            if let (Some(r), Some(b)) = (residual(h, t), bound(h, t, scale)) {
                if r <= b {
                    set.push(i);
                    cost += f64::from(r / b).powi(2);
                }
            }
        }
        (set, cost)
    };
    let mut best: Option<(Vec<usize>, f64)> = None;
    for a in 0..n {
        for b in a + 1..n {
            for c in b + 1..n {
                for d in c + 1..n {
                    let pick = [a, b, c, d];
                    let s4 = pick.map(|k| src[k]);
                    let d4 = pick.map(|k| dst[k]);
                    let Ok((h, _)) = fit::fit_homography(&s4, &d4) else {
                        continue;
                    };
                    let (set, cost) = inliers(&h);
                    let better = best.as_ref().is_none_or(|(bs, bc)| {
                        set.len() > bs.len() || (set.len() == bs.len() && cost < *bc)
                    });
                    if better {
                        best = Some((set, cost));
                    }
                }
            }
        }
    }
    let Some((mut set, _)) = best else {
        return seen.to_vec();
    };
    // Refit to the set until it stays (a few rounds; it shrinks or grows
    // by the touches near their bounds).
    for _ in 0..CONSENSUS_ROUNDS {
        let s: Vec<Vector2<f64>> = set.iter().map(|&i| contact64(&touches[i])).collect();
        let d: Vec<Vector2<f64>> = set.iter().map(|&i| touches[i].uv()).collect();
        let Ok((h, _)) = fit::fit_homography(&s, &d) else {
            break;
        };
        let (next, _) = inliers(&h);
        if next == set || next.len() < MIN_TARGETS {
            break;
        }
        set = next;
    }
    if set.len() < MIN_TARGETS {
        return seen.to_vec();
    }
    set
}

fn contact64(t: &TargetTouch) -> Vector2<f64> {
    t.contact.map_or(Vector2::zeros(), |c| c.cast::<f64>())
}

fn residual(h: &Matrix3<f64>, t: &TargetTouch) -> Option<f32> {
    fit::apply_homography(h, &contact64(t)).map(|p| (p - t.uv()).norm() as f32)
}

/// Display units per mm over the whole: the targets' RMS distance from
/// their centroid over the touches'.
fn global_scale(src: &[Vector2<f64>], dst: &[Vector2<f64>]) -> f64 {
    let spread = |p: &[Vector2<f64>]| {
        let c = p.iter().sum::<Vector2<f64>>() / p.len().max(1) as f64;
        (p.iter().map(|q| (q - c).norm_squared()).sum::<f64>() / p.len().max(1) as f64).sqrt()
    };
    spread(dst) / spread(src)
}

/// The largest residual a touch may have, display units: display units per
/// mm (the overall `scale`) times [`MIN_AIM_ERROR_MM`] or [`AIM_SPREADS`]
/// spreads. `None` (no touch fits) where H's own scale at the touch is
/// far from the overall one: H folds or stretches the surface there.
fn bound(h: &Matrix3<f64>, t: &TargetTouch, scale: f64) -> Option<f32> {
    let c = contact64(t);
    let at = fit::apply_homography(h, &c)?;
    let local = [Vector2::x(), Vector2::y()]
        .iter()
        .filter_map(|d| fit::apply_homography(h, &(c + d)).map(|p| (p - at).norm()))
        .fold(0.0f64, f64::max);
    let sane = scale.is_finite()
        && scale > 0.0
        && local > scale / MAX_SCALE_RATIO
        && local < scale * MAX_SCALE_RATIO;
    let mm = MIN_AIM_ERROR_MM.max(AIM_SPREADS * t.spread_mm);
    sane.then_some(scale as f32 * mm)
}

/// Q: the display's corners `workspace_uv` mapped back through H, or else
/// the convex hull of the target touches grown by `margin_mm`.
pub(crate) fn workspace_polygon(
    homography: &Homography,
    workspace_uv: Option<&[(f32, f32)]>,
    touches: &[Vector2<f64>],
    margin_mm: f32,
) -> Result<Polygon, CalibrateError> {
    let polygon: Vec<Vector2<f64>> = match workspace_uv {
        Some(uv) => {
            let inverse = homography
                .inverse()
                .ok_or_else(|| fail("workspace")("homography has no inverse"))?;
            uv.iter()
                .map(|&(u, v)| inverse.apply(&Vector2::new(u, v)).map(|p| p.cast::<f64>()))
                .collect::<Option<_>>()
                .ok_or_else(|| fail("workspace")("a workspace vertex maps to infinity"))?
        }
        None => {
            let hull = fit::convex_hull(touches).map_err(fail("workspace"))?;
            fit::grow_polygon(
                &hull,
                f64::from(margin_mm),
                omnisurf_core::config::MAX_POLYGON,
            )
            .map_err(fail("workspace"))?
        }
    };
    let vertices: Vec<Vector2<f32>> = polygon.iter().map(|p| p.cast::<f32>()).collect();
    Polygon::new_checked(&vertices).map_err(fail("workspace"))
}

/// The places seen in at least `needed` of `groups` (a point of the
/// group within `radius`): what stays while a finger moves on. Each place
/// is the first point met of it; points within half the radius of a place
/// already found are that place.
pub(crate) fn places_seen_in<T: RealField + Copy, const D: usize>(
    groups: &[Vec<SVector<T, D>>],
    radius: T,
    needed: usize,
) -> Vec<SVector<T, D>> {
    let seen_in = |p: &SVector<T, D>| {
        groups
            .iter()
            .filter(|points| points.iter().any(|q| (q - p).norm() <= radius))
            .count()
    };
    let half = radius / (T::one() + T::one());
    let mut places: Vec<SVector<T, D>> = Vec::new();
    for p in groups.iter().flatten() {
        if places.iter().all(|q| (q - p).norm() > half) && seen_in(p) >= needed {
            places.push(*p);
        }
    }
    places
}

#[cfg(test)]
mod tests {
    use super::*;

    fn target(u: f32, v: f32) -> Target {
        Target {
            frame_start: 0,
            frame_end: 7,
            u,
            v,
        }
    }

    #[test]
    fn the_place_held_in_most_frames_wins_over_lower_specks() {
        let finger = Vector2::new(100.0, 50.0);
        let frames: Vec<Vec<(Vector2<f32>, f32)>> = (0..8)
            .map(|i| {
                let speck = Vector2::new(-300.0 + 90.0 * i as f32, 200.0);
                let mut c = vec![(speck, 2.0)];
                if i != 3 {
                    c.push((finger + Vector2::new(0.5 * i as f32, 0.0), 9.0));
                }
                c
            })
            .collect();
        let t = TargetTouch::from_frames(target(1.0, 2.0), &frames, &[]);
        assert_eq!((t.seen, t.frames), (7, 8));
        let c = t.contact.unwrap_or_default();
        assert!((c - finger).norm() <= 3.5, "{c:?}");
        assert_eq!(t.value_mm, 9.0);
        // A knuckle held in every frame, higher up, is not the touch; a
        // place seen while nothing touched is none either.
        let mut knuckle = frames.clone();
        for c in knuckle.iter_mut() {
            c.push((Vector2::new(140.0, 60.0), 40.0));
        }
        let t = TargetTouch::from_frames(target(1.0, 2.0), &knuckle, &[]);
        assert_eq!(t.value_mm, 9.0);
        let t = TargetTouch::from_frames(target(1.0, 2.0), &knuckle, &[finger]);
        assert_eq!((t.value_mm, t.seen), (40.0, 8));
        // Specks alone are no touch.
        let specks: Vec<Vec<_>> = frames.iter().map(|c| vec![c[0]]).collect();
        let t = TargetTouch::from_frames(target(1.0, 2.0), &specks, &[]);
        assert!(t.contact.is_none() && t.seen == 1);
        assert!(t.to_string().contains("1 of 8 frames"), "{t}");
    }

    #[test]
    fn a_place_in_most_holds_is_fixed_and_each_finger_place_is_not() {
        let object = Vector2::new(-400.0, 1900.0);
        let holds: Vec<Hold> = (0..9)
            .map(|i| {
                let finger = Vector2::new(100.0 * i as f32, 500.0);
                (0..6)
                    .map(|f| {
                        let mut c = vec![(finger, 0.0)];
                        if f % 2 == 0 {
                            c.push((object + Vector2::new(f as f32, 0.0), 0.0));
                        }
                        c
                    })
                    .collect()
            })
            .collect();
        let fixed = TargetTouch::fixed_places(&holds);
        assert_eq!(fixed.len(), 1, "{fixed:?}");
        assert!((fixed[0] - object).norm() < 5.0);
        let t = TargetTouch::from_frames(target(0.0, 0.0), &holds[4], &fixed);
        assert_eq!(t.contact, Some(Vector2::new(400.0, 500.0)));
    }

    fn touch(u: f32, v: f32, contact: Vector2<f32>) -> TargetTouch {
        TargetTouch {
            target: target(u, v),
            frames: 8,
            seen: 8,
            contact: Some(contact),
            spread_mm: 1.0,
            value_mm: 5.0,
            value_spread_mm: 0.5,
            residual: None,
            outlier: false,
            above_tips: false,
        }
    }

    /// Nine targets at 2 display units per mm; where the fingertip was
    /// hidden at three of them, the fist above it was seen 45 mm higher and
    /// 50 mm back: those are left out and said, H is the tips'.
    #[test]
    fn a_fist_above_a_hidden_tip_is_left_out() {
        let tips: Vec<TargetTouch> = (0..9)
            .map(|i| {
                let (x, y) = ((i % 3) as f32 * 200.0, (i / 3) as f32 * 150.0);
                touch(2.0 * x + 100.0, 2.0 * y + 50.0, Vector2::new(x, y))
            })
            .collect();
        let mut touches = tips.clone();
        for t in touches.iter_mut().take(3) {
            t.contact = t.contact.map(|c| c + Vector2::new(0.0, -50.0));
            t.value_mm = 50.0;
        }
        mark_above_tips(&mut touches);
        assert_eq!(touches.iter().filter(|t| t.above_tips).count(), 3);
        assert!(
            touches[0].to_string().contains("fingertip hidden"),
            "{}",
            touches[0]
        );
        let (_, rms) = fit_homography(&mut touches).unwrap_or((Matrix3::zeros(), f64::MAX));
        assert!(rms < 1e-3, "{rms}");
        // Touches a few mm apart in height are all fingertips.
        let mut even = tips;
        for (i, t) in even.iter_mut().enumerate() {
            t.value_mm = 10.0 + i as f32;
        }
        mark_above_tips(&mut even);
        assert!(even.iter().all(|t| !t.above_tips));
    }

    /// Targets at 2 display units per mm; one touch 40 mm off.
    #[test]
    fn a_touch_off_its_target_is_left_out_and_named() {
        let mut touches: Vec<TargetTouch> = (0..9)
            .map(|i| {
                let (x, y) = ((i % 3) as f32 * 200.0, (i / 3) as f32 * 150.0);
                touch(2.0 * x + 100.0, 2.0 * y + 50.0, Vector2::new(x, y))
            })
            .collect();
        touches[4].contact = touches[4].contact.map(|c| c + Vector2::new(40.0, 0.0));
        let (h, rms) = fit_homography(&mut touches).unwrap_or((Matrix3::zeros(), f64::MAX));
        assert!(rms < 1e-3, "{rms}");
        assert!(touches[4].outlier && touches.iter().filter(|t| t.outlier).count() == 1);
        assert!((touches[4].residual.unwrap_or(0.0) - 80.0).abs() < 0.5);
        assert!((h[(0, 0)] / h[(2, 2)] - 2.0).abs() < 1e-6);
        // Three touches off, in ways no H explains, with five targets: refused.
        let mut few: Vec<TargetTouch> = touches[..5].to_vec();
        for (k, t) in few.iter_mut().enumerate().take(3) {
            t.contact = t
                .contact
                .map(|c| c + Vector2::new(0.0, 60.0 * (k as f32 + 1.0)));
        }
        let e = fit_homography(&mut few)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            e.contains("do not agree") && e.contains("H residual"),
            "{e}"
        );
    }

    /// A measured calibration (a randomised flat rig seen from 1.3 m at 33°):
    /// eight touches, the third 116 mm off where its row and column put it.
    /// Dropping the worst of a fit to all left out the second, fifth and
    /// sixth and kept the third; the consensus leaves out only the third.
    #[test]
    fn one_touch_far_off_does_not_outvote_good_ones() {
        let measured = [
            (59.7, 43.5, 136.0, 751.5, 4.1),
            (199.0, 43.5, 3.1, 791.8, 5.2),
            (338.3, 43.5, -123.9, 948.1, 6.3),
            (59.7, 145.0, 108.9, 654.7, 5.3),
            (199.0, 145.0, -25.1, 686.2, 4.4),
            (338.3, 145.0, -159.7, 722.1, 3.6),
            (59.7, 246.5, 79.8, 550.7, 3.2),
            (338.3, 246.5, -185.8, 631.5, 4.5),
        ];
        let mut touches: Vec<TargetTouch> = measured
            .iter()
            .map(|&(u, v, x, y, spread_mm)| TargetTouch {
                spread_mm,
                ..touch(u, v, Vector2::new(x, y))
            })
            .collect();
        let fitted = fit_homography(&mut touches);
        assert!(fitted.is_ok(), "{fitted:?}");
        let out: Vec<usize> = (0..touches.len()).filter(|&i| touches[i].outlier).collect();
        assert_eq!(out, [2], "{}", TouchList(&touches));
    }

    #[test]
    fn too_few_touches_seen_say_which_were_not() {
        let mut touches: Vec<TargetTouch> = (0..6)
            .map(|i| touch(i as f32, 0.0, Vector2::new(i as f32 * 10.0, (i * i) as f32)))
            .collect();
        touches[1].contact = None;
        touches[1].seen = 0;
        touches[2].contact = None;
        let e = fit_homography(&mut touches)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            e.contains("4 of 6 targets") && e.contains("no fingertip seen"),
            "{e}"
        );
        assert!(
            e.contains("2. target (1.0, 0.0)") && e.contains("not seen"),
            "{e}"
        );
    }
}
