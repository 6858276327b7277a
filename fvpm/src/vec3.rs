//! Three-vectors as plain arrays (m, or dimensionless for directions).

/// A three-vector.
pub type V3 = [f64; 3];

/// a + b.
#[inline]
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// a − b.
#[inline]
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `v` reflected through the planes x_d = 0 of the axes `flip`.
#[inline]
pub fn reflect(v: V3, flip: [bool; 3]) -> V3 {
    std::array::from_fn(|d| if flip[d] { -v[d] } else { v[d] })
}

/// s a.
#[inline]
pub fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// a · b.
#[inline]
pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// a × b.
#[inline]
pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// |a|.
#[inline]
pub fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}

/// a += s b.
#[inline]
pub fn axpy(a: &mut V3, s: f64, b: V3) {
    a[0] += s * b[0];
    a[1] += s * b[1];
    a[2] += s * b[2];
}

/// Two unit vectors completing the unit vector `u` to a right-handed basis
/// (e1 × e2 = u).
pub fn basis(u: V3) -> (V3, V3) {
    // Start from the axis least aligned with u.
    let a = if u[0].abs() <= u[1].abs() && u[0].abs() <= u[2].abs() {
        [1.0, 0.0, 0.0]
    } else if u[1].abs() <= u[2].abs() {
        [0.0, 1.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    let e1 = cross(a, u);
    let e1 = scale(e1, 1.0 / norm(e1));
    let e2 = cross(u, e1);
    (e1, e2)
}
