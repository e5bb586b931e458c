//! Matterport3DSimulator's angle conventions (docs/DESIGN.md section 2), as pure functions.
//!
//! Heading is measured from +y, clockwise positive; elevation up positive; radians. The 36
//! discrete views are `v = h + 12 * e` with heading `h * 30 deg` and elevation `(e - 1) * 30 deg`.

use std::f64::consts::{PI, TAU};

pub const VIEWS: usize = 36;
pub const HEADINGS: usize = 12;
pub const VIEW_STEP: f64 = PI / 6.0;
pub const IMAGE_WIDTH: f64 = 640.0;
pub const IMAGE_HEIGHT: f64 = 480.0;
/// Vertical field of view of every discrete view.
pub const VFOV: f64 = PI / 3.0;

/// Wraps an angle to (-pi, pi].
pub fn wrap_pi(a: f64) -> f64 {
    let mut x = a.rem_euclid(TAU);
    if x > PI {
        x -= TAU;
    }
    x
}

/// Wraps an angle to [0, 2pi).
pub fn wrap_tau(a: f64) -> f64 {
    let x = a.rem_euclid(TAU);
    if x >= TAU {
        0.0
    } else {
        x
    }
}

/// Absolute heading of the direction `d = to - from` (from +y, clockwise).
pub fn heading_of(d: [f64; 3]) -> f64 {
    wrap_tau(d[0].atan2(d[1]))
}

/// Elevation of direction `d`: `atan2(dz, |dxy|)`.
pub fn elevation_of(d: [f64; 3]) -> f64 {
    d[2].atan2(d[0].hypot(d[1]))
}

pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = sub(a, b);
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

/// Heading of `to` seen from `from` relative to the agent's `heading`, wrapped to (-pi, pi].
pub fn relative_heading(from: [f64; 3], to: [f64; 3], heading: f64) -> f64 {
    wrap_pi(heading_of(sub(to, from)) - heading)
}

/// Heading of view `v` (absolute, the views are fixed in the world frame).
pub fn view_heading(v: usize) -> f64 {
    (v % HEADINGS) as f64 * VIEW_STEP
}

/// Elevation of view `v`: -30, 0 or +30 degrees.
pub fn view_elevation(v: usize) -> f64 {
    ((v / HEADINGS) as f64 - 1.0) * VIEW_STEP
}

/// The discrete view nearest to an absolute direction. Heading and elevation are independent
/// axes of the view grid, so the nearest view rounds each one; elevation saturates at +-30 deg.
pub fn view_index(heading: f64, elevation: f64) -> usize {
    let h = (wrap_tau(heading) / VIEW_STEP).round() as usize % HEADINGS;
    let e = ((elevation / VIEW_STEP).round() + 1.0).clamp(0.0, 2.0) as usize;
    h + HEADINGS * e
}

/// Focal length in pixels of the 640x480 camera with a 60 degree vertical field of view.
pub fn focal_length() -> f64 {
    (IMAGE_HEIGHT / 2.0) / (VFOV / 2.0).tan()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn wrap_ranges() {
        assert!(close(wrap_pi(PI), PI));
        assert!(close(wrap_pi(-PI), PI));
        assert!(close(wrap_pi(3.0 * PI / 2.0), -PI / 2.0));
        assert!(close(wrap_tau(-PI / 2.0), 3.0 * PI / 2.0));
    }

    #[test]
    fn heading_is_clockwise_from_plus_y() {
        assert!(close(heading_of([0.0, 1.0, 0.0]), 0.0));
        assert!(close(heading_of([1.0, 0.0, 0.0]), PI / 2.0)); // east = turn right
        assert!(close(heading_of([0.0, -1.0, 0.0]), PI));
        assert!(close(heading_of([-1.0, 0.0, 0.0]), 3.0 * PI / 2.0));
    }

    #[test]
    fn relative_heading_and_elevation() {
        let a = [0.0, 0.0, 0.0];
        // Target due east while facing north: 90 degrees to the right.
        assert!(close(relative_heading(a, [2.0, 0.0, 0.0], 0.0), PI / 2.0));
        // Facing east, a target due north is 90 degrees to the left.
        assert!(close(
            relative_heading(a, [0.0, 2.0, 0.0], PI / 2.0),
            -PI / 2.0
        ));
        assert!(close(elevation_of([3.0, 4.0, 5.0]), (5.0f64 / 5.0).atan()));
        assert!(close(distance(a, [3.0, 4.0, 12.0]), 13.0));
    }

    #[test]
    fn view_indices_follow_mattersim() {
        assert_eq!(view_index(0.0, 0.0), 12);
        assert_eq!(view_index(PI / 2.0, 0.0), 15);
        assert_eq!(view_index(-0.1, -0.6), 0); // just left of north, looking down
        assert_eq!(view_index(11.6 * VIEW_STEP, 1.0), 24); // rounds up to heading 0
        assert_eq!(view_index(PI, 0.2), 18);
        for v in 0..VIEWS {
            assert_eq!(view_index(view_heading(v), view_elevation(v)), v);
        }
        assert!(close(focal_length(), 240.0 / (PI / 6.0).tan()));
    }
}
