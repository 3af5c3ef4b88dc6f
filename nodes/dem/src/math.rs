//! Dimension-dependent types, in the dimforge manner: the same source is
//! compiled once with `dim2` (disks) and once with `dim3` (spheres), so the
//! hot loops work on concrete, fixed-size types.

#[cfg(all(feature = "dim2", feature = "dim3"))]
compile_error!("enable exactly one of the features `dim2` and `dim3`");

/// Spatial dimension.
#[cfg(feature = "dim2")]
pub const DIM: usize = 2;
#[cfg(feature = "dim3")]
pub const DIM: usize = 3;

/// Number of rotational degrees of freedom per grain.
#[cfg(feature = "dim2")]
pub const ROT_DIM: usize = 1;
#[cfg(feature = "dim3")]
pub const ROT_DIM: usize = 3;

/// Number of rigid walls of the box: a pair per axis.
pub const N_WALLS: usize = 2 * DIM;

/// A position, velocity or force.
pub type Vector = nalgebra::SVector<f64, DIM>;

/// An angular velocity or torque: a scalar about z in 2D, a vector in 3D.
#[cfg(feature = "dim2")]
pub type AngVector = f64;
#[cfg(feature = "dim3")]
pub type AngVector = nalgebra::Vector3<f64>;

/// The zero angular vector.
#[cfg(feature = "dim2")]
pub const fn ang_zero() -> AngVector {
    0.0
}
#[cfg(feature = "dim3")]
pub fn ang_zero() -> AngVector {
    AngVector::zeros()
}

/// `w x r`: velocity of a point at offset `r` of a body spinning at `w`.
#[cfg(feature = "dim2")]
#[inline(always)]
pub fn ang_cross(w: AngVector, r: Vector) -> Vector {
    Vector::new(-w * r.y, w * r.x)
}
#[cfg(feature = "dim3")]
#[inline(always)]
pub fn ang_cross(w: AngVector, r: Vector) -> Vector {
    w.cross(&r)
}

/// `r x f`: moment of force `f` applied at offset `r`.
#[cfg(feature = "dim2")]
#[inline(always)]
pub fn moment(r: Vector, f: Vector) -> AngVector {
    r.x * f.y - r.y * f.x
}
#[cfg(feature = "dim3")]
#[inline(always)]
pub fn moment(r: Vector, f: Vector) -> AngVector {
    r.cross(&f)
}

/// Squared norm of an angular vector.
#[cfg(feature = "dim2")]
#[inline(always)]
pub fn ang_norm_squared(w: AngVector) -> f64 {
    w * w
}
#[cfg(feature = "dim3")]
#[inline(always)]
pub fn ang_norm_squared(w: AngVector) -> f64 {
    w.norm_squared()
}

/// Angular components as a slice (for flat output arrays).
#[cfg(feature = "dim2")]
pub fn ang_components(w: &AngVector) -> &[f64] {
    std::slice::from_ref(w)
}
#[cfg(feature = "dim3")]
pub fn ang_components(w: &AngVector) -> &[f64] {
    w.as_slice()
}

/// Build an angular vector from `ROT_DIM` components.
#[cfg(feature = "dim2")]
pub fn ang_from_slice(c: &[f64]) -> AngVector {
    c[0]
}
#[cfg(feature = "dim3")]
pub fn ang_from_slice(c: &[f64]) -> AngVector {
    AngVector::from_column_slice(c)
}

/// Volume of a grain of radius `r` (area in 2D).
#[cfg(feature = "dim2")]
pub fn grain_volume(r: f64) -> f64 {
    std::f64::consts::PI * r * r
}
#[cfg(feature = "dim3")]
pub fn grain_volume(r: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * r * r * r
}

/// Moment of inertia per `m r^2`: uniform disk 1/2, uniform sphere 2/5.
#[cfg(feature = "dim2")]
pub const INERTIA_FACTOR: f64 = 0.5;
#[cfg(feature = "dim3")]
pub const INERTIA_FACTOR: f64 = 0.4;

/// A tangential quantity of a contact (spring stretch, sliding velocity,
/// tangential force): in 2D its component along t = (-n_y, n_x), which
/// turns with the contact by itself; in 3D a vector in the tangent plane.
#[cfg(feature = "dim2")]
pub type Tangent = f64;
#[cfg(feature = "dim3")]
pub type Tangent = nalgebra::Vector3<f64>;

#[cfg(feature = "dim2")]
pub const fn tangent_zero() -> Tangent {
    0.0
}
#[cfg(feature = "dim3")]
pub fn tangent_zero() -> Tangent {
    Tangent::zeros()
}

#[cfg(feature = "dim2")]
#[inline(always)]
pub fn tangent_norm_squared(t: Tangent) -> f64 {
    t * t
}
#[cfg(feature = "dim3")]
#[inline(always)]
pub fn tangent_norm_squared(t: Tangent) -> f64 {
    t.norm_squared()
}

/// Turn a tangential spring into the tangent plane of the current normal
/// `n`, keeping its length (in 2D it is stored along t: nothing to do).
#[cfg(feature = "dim2")]
#[inline(always)]
pub fn tangent_rotate(spring: Tangent, _n: &Vector) -> Tangent {
    spring
}
#[cfg(feature = "dim3")]
#[inline(always)]
pub fn tangent_rotate(spring: Tangent, n: &Vector) -> Tangent {
    let len2 = spring.norm_squared();
    if len2 == 0.0 {
        return spring;
    }
    let s = spring - n * n.dot(&spring);
    let s2 = s.norm_squared();
    if s2 > 0.0 {
        s * (len2 / s2).sqrt()
    } else {
        Tangent::zeros()
    }
}

/// The tangential part of a relative velocity `v` at normal `n`.
#[cfg(feature = "dim2")]
#[inline(always)]
pub fn tangent_of(v: &Vector, n: &Vector) -> Tangent {
    n.x * v.y - n.y * v.x
}
#[cfg(feature = "dim3")]
#[inline(always)]
pub fn tangent_of(v: &Vector, n: &Vector) -> Tangent {
    v - n * n.dot(v)
}

/// The tangential quantity as a vector in space.
#[cfg(feature = "dim2")]
#[inline(always)]
pub fn tangent_vector(t: Tangent, n: &Vector) -> Vector {
    Vector::new(-n.y * t, n.x * t)
}
#[cfg(feature = "dim3")]
#[inline(always)]
pub fn tangent_vector(t: Tangent, _n: &Vector) -> Vector {
    t
}

/// `(r_i w_i + r_j w_j) x n` as a tangential quantity.
#[cfg(feature = "dim2")]
#[inline(always)]
pub fn spin_tangent(spin: AngVector, _n: &Vector) -> Tangent {
    spin
}
#[cfg(feature = "dim3")]
#[inline(always)]
pub fn spin_tangent(spin: AngVector, n: &Vector) -> Tangent {
    spin.cross(n)
}

/// `n x F_t`, whose negative times a radius is the torque on either grain.
#[cfg(feature = "dim2")]
#[inline(always)]
pub fn tangent_moment(t: Tangent, _n: &Vector) -> AngVector {
    t
}
#[cfg(feature = "dim3")]
#[inline(always)]
pub fn tangent_moment(t: Tangent, n: &Vector) -> AngVector {
    n.cross(&t)
}
