//! Estimators: what the render loop asks for, one pass at a time, and the one place where a
//! method becomes code ([`estimator_for`]).
//!
//! The VPL methods of docs/design.md section 6 share the VPL sets, the shadow rays and the
//! pixel structure ([`vpl_pass`]: shooting, the per-pixel classes, the gather of [`gather`],
//! the missing-mass normalisations). They differ only in their [`Weighting`], one file each:
//!
//! | method | file | numerator term | denominator term |
//! | --- | --- | --- | --- |
//! | `vpl` | [`vpl`] | `c_y` (`G` clamped with `--clamp`) | none |
//! | `wis-step` | [`wis_step`] | `c_y` of VPLs with a density | `pdf_x(w_xy) J(x->y) A_y / k` |
//! | `wis-path` | [`wis_path`] | `c_y` | `t_k r_y / N_L` |
//! | `wis-hybrid` | [`wis_hybrid`] | `c_y^s`, the part of `G` above a growing bound (`c_y^b` plain) | as `wis-step` |
//! | `vsl` | [`vsl`] | `c_y` with `G` over the solid angle of a sphere of kNN radius | none |
//!
//! `vpl --glimit G --compensate` adds Kollig-Keller compensation ([`compensation`]).
//!
//! Adding a VPL method is one new file with its [`Weighting`] and one line in
//! [`estimator_for`].

pub mod camera_walk;
pub mod compensation;
pub mod gather;
pub mod vpl;
pub mod vpl_pass;
pub mod vsl;
pub mod wis_hybrid;
pub mod wis_path;
pub mod wis_step;

use self::gather::Connection;
use self::vpl_pass::VplEstimator;
use super::ao::{AmbientOcclusion, Normals};
use super::normalize::WalkModel;
use super::plan::Plan;
use super::pt::PathTracer;
use super::vpl_set::VplSet;
use super::{Context, PixelEstimator, Worker};
use crate::film::PixelSample;
use crate::material::Material;
use crate::options::{Method, VplOptions};
use crate::scene::Scene;
use crate::stats::Counters;

/// What one pass is asked to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PassSpec {
    /// The render's seed.
    pub seed: u64,
    /// The pass number (its random streams derive from it).
    pub index: u32,
    /// Light paths the pass shoots (VPL methods).
    pub light_paths: u32,
    /// Camera samples per pixel; the VPL methods split the pass's VPLs into this many
    /// interleaved subsets, one per sample (docs/design.md section 11).
    pub samples: u32,
    /// Camera samples per pixel in the earlier passes of the same parity: the pass's samples
    /// are numbers `first_sample..first_sample + samples` of each pixel's Sobol points of its
    /// half (even and odd passes have independent points, docs/design.md section 2).
    pub first_sample: u64,
}

/// Supplies the pixel estimator of each pass (VPL methods shoot a new VPL set per pass).
pub trait Estimator: Sync {
    /// Prepares the pass `pass` and returns its pixel estimator.
    fn begin_pass<'a>(
        &'a self,
        ctx: &Context,
        pass: &PassSpec,
        counters: &mut Counters,
    ) -> Box<dyn PixelEstimator + 'a>;
}

/// An estimator without per-pass state.
pub struct Stateless<E>(pub E);

impl<E: PixelEstimator> Estimator for Stateless<E> {
    fn begin_pass<'a>(
        &'a self,
        _ctx: &Context,
        _pass: &PassSpec,
        _counters: &mut Counters,
    ) -> Box<dyn PixelEstimator + 'a> {
        Box::new(Borrowed(&self.0))
    }
}

struct Borrowed<'a, E>(&'a E);

impl<E: PixelEstimator> PixelEstimator for Borrowed<'_, E> {
    fn sample(
        &self,
        ctx: &Context,
        px: u32,
        py: u32,
        sample: u32,
        worker: &mut Worker,
    ) -> PixelSample {
        self.0.sample(ctx, px, py, sample, worker)
    }
}

/// What distinguishes one VPL method from another: the per-pass preparation of its VPL set,
/// the geometry term of each contribution `c_y`, and the term each connection adds to the
/// denominator `D(x)` (docs/design.md section 6).
pub trait Weighting: Sync {
    /// Whether the method divides by a denominator (weighted importance sampling).
    fn is_weighted(&self) -> bool;

    /// Prepares a freshly shot VPL set (`wis-step`: its kNN areas).
    fn prepare(
        &self,
        _ctx: &Context,
        _vpls: &mut VplSet,
        _seed: u64,
        _pass: u32,
        _counters: &mut Counters,
    ) {
    }

    /// Whether VPL `i` is a sample of the estimator (numerator and denominator alike).
    #[inline]
    fn is_sample(&self, _vpls: &VplSet, _i: usize) -> bool {
        true
    }

    /// `G(x, y)` as the contribution uses it.
    #[inline]
    fn g(&self, _vpls: &VplSet, c: &Connection) -> f32 {
        c.g()
    }

    /// The connection whose direction and cosines the BSDFs and `G` of `c_y` are evaluated
    /// with (the shadow ray always goes to the VPL): `c` itself but for `vsl`, which draws a
    /// direction in the cone of the VPL's sphere where either end is `glossy`. `None`: the
    /// drawn direction is below a horizon and the connection contributes nothing.
    #[inline]
    fn shading(
        &self,
        _vpls: &VplSet,
        _x: &crate::transport::receiver::Receiver,
        c: &Connection,
        _glossy: bool,
    ) -> Option<Connection> {
        Some(*c)
    }

    /// The connection's term of `D(x)`; `pdf_x = pdf_x(w_xy | wo)`, `vpl_bsdf` the VPL's
    /// material. Called only for weighted methods.
    #[inline]
    fn density_term(
        &self,
        _vpls: &VplSet,
        _c: &Connection,
        _pdf_x: f32,
        _vpl_bsdf: &Material,
    ) -> f64 {
        0.0
    }

    /// The bound on `G` at which pass `pass` splits each contribution into a plain and a
    /// weighted part (`wis-hybrid`); `None`: no split, everything is weighted (or plain).
    fn split(&self, _pass: u32) -> Option<f32> {
        None
    }

    /// What a gathering walk of `--normalize object` must reach to count as covered (`None`
    /// for an unweighted method, which has no denominator to normalise).
    fn walk_model<'a>(&self, vpls: &'a VplSet) -> Option<WalkModel<'a>>;
}

/// The estimator of `method` on `scene`: the registration of every method. `plan` is the
/// render's plan for this method ([`crate::transport::plan::plan`]).
pub fn estimator_for(
    method: Method,
    options: &VplOptions,
    plan: &Plan,
    scene: &Scene,
) -> Box<dyn Estimator> {
    match method {
        Method::Pt => Box::new(Stateless(PathTracer)),
        Method::Vpl => {
            let diagonal = scene.diagonal();
            let weighting = vpl::Unweighted::new(options.clamp, options.bound(), diagonal);
            let mut estimator = VplEstimator::new(weighting, options.clone(), plan.clone());
            estimator.compensation = options.bound().filter(|_| options.compensate).map(|g| {
                compensation::Compensation {
                    bound: vpl::g_bound(g, diagonal),
                    rays: options.compensation_rays,
                }
            });
            Box::new(estimator)
        }
        Method::WisStep => vpl_estimator(wis_step::SingleStep::new(options), options, plan),
        Method::WisPath => {
            vpl_estimator(wis_path::FullPath::new(options.gather_model), options, plan)
        }
        Method::WisHybrid => vpl_estimator(
            wis_hybrid::HybridStep::new(options, scene.diagonal()),
            options,
            plan,
        ),
        Method::Vsl => vpl_estimator(vsl::Spherical::new(options), options, plan),
        Method::Ao => Box::new(Stateless(AmbientOcclusion {
            radius: 0.1 * scene.diagonal(),
        })),
        Method::Normals => Box::new(Stateless(Normals)),
    }
}

/// A VPL method with the weights of `weighting` (monomorphised, so the gather loop calls the
/// weighting's terms without dynamic dispatch).
fn vpl_estimator<W: Weighting + 'static>(
    weighting: W,
    options: &VplOptions,
    plan: &Plan,
) -> Box<dyn Estimator> {
    Box::new(VplEstimator::new(weighting, options.clone(), plan.clone()))
}
