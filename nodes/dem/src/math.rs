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
