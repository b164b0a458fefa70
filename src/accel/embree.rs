//! Safe wrapper over Embree 3 or 4 (whichever `build.rs` found). The only `unsafe` in the crate.
//!
//! Typestate: a [`SceneBuilder`] takes meshes, [`SceneBuilder::commit`] turns it into a
//! read-only [`CommittedScene`], the only type that can be queried and the only one shared
//! between threads. Embree errors reach Rust through the device's error callback.

#![allow(unsafe_code)]

use super::{Accel, Hit, HitFilter, Ray};
use glam::Vec3;
use std::ffi::{c_char, c_void, CStr, CString};
use std::sync::{Arc, Mutex};

#[allow(
    non_upper_case_globals,
    non_camel_case_types,
    non_snake_case,
    dead_code,
    clippy::all
)]
mod ffi {
    include!(concat!(env!("OUT_DIR"), "/embree_bindings.rs"));
}

/// An error reported by Embree.
#[derive(Debug, thiserror::Error)]
pub enum EmbreeError {
    #[error("Embree error: {0}")]
    Device(String),
    #[error("Embree could not {0}")]
    Call(&'static str),
}

/// Messages collected by the error callback, shared with every scene of the device.
type ErrorLog = Mutex<Vec<String>>;

struct DeviceInner {
    raw: ffi::RTCDevice,
    // Boxed so the pointer handed to Embree stays valid while the device lives.
    errors: Box<ErrorLog>,
}

impl DeviceInner {
    /// Turns the errors the callback collected since the last call into one Rust error.
    fn take_error(&self) -> Result<(), EmbreeError> {
        let mut log = self.errors.lock().unwrap_or_else(|e| e.into_inner());
        if log.is_empty() {
            Ok(())
        } else {
            let message = log.join("; ");
            log.clear();
            Err(EmbreeError::Device(message))
        }
    }
}

impl Drop for DeviceInner {
    fn drop(&mut self) {
        // SAFETY: `raw` came from rtcNewDevice and is released exactly once, after every scene
        // (each holds an Arc to this) has been released.
        unsafe { ffi::rtcReleaseDevice(self.raw) }
    }
}

// SAFETY: an RTCDevice is thread-safe per Embree's API; the error log is behind a Mutex.
unsafe impl Send for DeviceInner {}
// SAFETY: as above.
unsafe impl Sync for DeviceInner {}

unsafe extern "C" fn error_callback(
    user: *mut c_void,
    code: ffi::RTCError,
    message: *const c_char,
) {
    let text = if message.is_null() {
        String::from("(no message)")
    } else {
        // SAFETY: Embree passes a NUL-terminated string valid for the duration of the call.
        unsafe { CStr::from_ptr(message) }
            .to_string_lossy()
            .into_owned()
    };
    // SAFETY: `user` is the Box<ErrorLog> registered in Device::new, alive as long as the device.
    let log = unsafe { &*(user as *const ErrorLog) };
    log.lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(format!("{text} (code {code})"));
}

/// An Embree device.
#[derive(Clone)]
pub struct Device {
    inner: Arc<DeviceInner>,
}

impl Device {
    /// Creates a device with an Embree configuration string such as `"threads=2"`.
    pub fn new(config: &str) -> Result<Device, EmbreeError> {
        let config = CString::new(config).map_err(|_| EmbreeError::Call("parse the config"))?;
        // SAFETY: `config` is a valid NUL-terminated string for the duration of the call.
        let raw = unsafe { ffi::rtcNewDevice(config.as_ptr()) };
        if raw.is_null() {
            // SAFETY: rtcGetDeviceError accepts a null device and reports the creation error.
            let code = unsafe { ffi::rtcGetDeviceError(std::ptr::null_mut()) };
            return Err(EmbreeError::Device(format!(
                "rtcNewDevice failed (code {code})"
            )));
        }
        let errors: Box<ErrorLog> = Box::new(Mutex::new(Vec::new()));
        let user = &*errors as *const ErrorLog as *mut c_void;
        // SAFETY: `raw` is a live device; `user` points into `errors`, which DeviceInner keeps
        // alive until after rtcReleaseDevice.
        unsafe { ffi::rtcSetDeviceErrorFunction(raw, Some(error_callback), user) };
        Ok(Device {
            inner: Arc::new(DeviceInner { raw, errors }),
        })
    }

    /// Starts a new scene.
    pub fn new_scene(&self) -> Result<SceneBuilder, EmbreeError> {
        // SAFETY: the device is alive (we hold an Arc to it).
        let raw = unsafe { ffi::rtcNewScene(self.inner.raw) };
        self.inner.take_error()?;
        if raw.is_null() {
            return Err(EmbreeError::Call("create a scene"));
        }
        Ok(SceneBuilder {
            device: self.inner.clone(),
            raw,
            prims: Vec::new(),
            next_prim: 0,
            hooks: Vec::new(),
        })
    }
}

/// A scene being assembled: meshes can be added, nothing can be queried yet.
pub struct SceneBuilder {
    device: Arc<DeviceInner>,
    raw: ffi::RTCScene,
    /// How each geometry's triangle ids map to soup indices, indexed by geometry id.
    prims: Vec<PrimIds>,
    /// The soup index of the next unlisted geometry's first triangle.
    next_prim: u32,
    /// The filters of filtered geometries, which Embree holds pointers to: boxed, so that
    /// they stay where they are when the vector grows.
    #[allow(clippy::vec_box)]
    hooks: Vec<Box<FilterHook>>,
}

/// The soup indices of one geometry's triangles.
enum PrimIds {
    /// Consecutive, from this one.
    From(u32),
    /// As listed.
    Listed(Vec<u32>),
}

impl PrimIds {
    #[inline]
    fn soup_index(&self, prim_id: u32) -> u32 {
        match self {
            PrimIds::From(first) => first + prim_id,
            PrimIds::Listed(ids) => ids[prim_id as usize],
        }
    }
}

/// A filtered geometry's user data: the shim's record, and what its callback needs. Boxed, so
/// that the pointer Embree keeps stays valid while the scene lives.
#[repr(C)]
struct FilterHook {
    /// First, so that a pointer to the hook is one to the record.
    record: ffi::wisp_hit_filter,
    filter: Arc<dyn HitFilter>,
    /// Soup index of each of the geometry's triangles.
    prims: Vec<u32>,
}

/// The shim's callback: asks the hook's filter about a candidate hit. It must not unwind into
/// Embree: a panicking filter aborts the process (as any panic across `extern "C"` does).
unsafe extern "C" fn accepts_hit(
    user: *mut c_void,
    prim: u32,
    u: f32,
    v: f32,
    org: *const f32,
    dir: *const f32,
) -> i32 {
    // SAFETY: `user` is the FilterHook registered with this geometry, alive as long as the
    // scene (CommittedScene keeps it); `org` and `dir` point to three floats each on the
    // shim's stack for the duration of the call.
    let (hook, org, dir) = unsafe {
        (
            &*(user as *const FilterHook),
            *(org as *const [f32; 3]),
            *(dir as *const [f32; 3]),
        )
    };
    let ray = Ray::new(Vec3::from_array(org), Vec3::from_array(dir), f32::INFINITY);
    i32::from(hook.filter.accepts(hook.prims[prim as usize], u, v, &ray))
}

impl SceneBuilder {
    /// Adds a triangle mesh and returns its geometry id. Hits report triangle indices counted
    /// across the meshes added this way, in the order they were added.
    pub fn add_triangle_mesh(
        &mut self,
        positions: &[Vec3],
        indices: &[[u32; 3]],
    ) -> Result<u32, EmbreeError> {
        let first = self.next_prim;
        let id = self.add_geometry(positions, indices, PrimIds::From(first), None)?;
        self.next_prim = first + indices.len() as u32;
        Ok(id)
    }

    /// Adds a triangle mesh whose triangle `i` hits report as `soup_ids[i]`, every candidate
    /// hit decided by `filter` if there is one; returns its geometry id.
    pub fn add_listed_triangle_mesh(
        &mut self,
        positions: &[Vec3],
        indices: &[[u32; 3]],
        soup_ids: Vec<u32>,
        filter: Option<Arc<dyn HitFilter>>,
    ) -> Result<u32, EmbreeError> {
        if soup_ids.len() != indices.len() {
            return Err(EmbreeError::Call("list one soup index per triangle"));
        }
        let hook = filter.map(|filter| {
            Box::new(FilterHook {
                record: ffi::wisp_hit_filter {
                    accepts: Some(accepts_hit),
                    user: std::ptr::null_mut(),
                },
                filter,
                prims: soup_ids.clone(),
            })
        });
        self.add_geometry(positions, indices, PrimIds::Listed(soup_ids), hook)
    }

    fn add_geometry(
        &mut self,
        positions: &[Vec3],
        indices: &[[u32; 3]],
        prims: PrimIds,
        hook: Option<Box<FilterHook>>,
    ) -> Result<u32, EmbreeError> {
        if let Some(bad) = indices
            .iter()
            .flatten()
            .find(|&&i| i as usize >= positions.len())
        {
            return Err(EmbreeError::Device(format!(
                "triangle index {bad} out of range for {} vertices",
                positions.len()
            )));
        }
        // SAFETY: the device is alive; the geometry is released below after attaching.
        let geom = unsafe { ffi::rtcNewGeometry(self.device.raw, ffi::RTC_GEOMETRY_TYPE_TRIANGLE) };
        self.device.take_error()?;
        if geom.is_null() {
            return Err(EmbreeError::Call("create a triangle geometry"));
        }
        // SAFETY: `geom` is live. Embree allocates the buffers (with the padding its SIMD loads
        // need) and returns pointers to at least count * stride bytes, which we fill exactly.
        let id = unsafe {
            let vertex_ptr = ffi::rtcSetNewGeometryBuffer(
                geom,
                ffi::RTC_BUFFER_TYPE_VERTEX,
                0,
                ffi::RTC_FORMAT_FLOAT3,
                12,
                positions.len(),
            ) as *mut [f32; 3];
            let index_ptr = ffi::rtcSetNewGeometryBuffer(
                geom,
                ffi::RTC_BUFFER_TYPE_INDEX,
                0,
                ffi::RTC_FORMAT_UINT3,
                12,
                indices.len(),
            ) as *mut [u32; 3];
            if vertex_ptr.is_null() || index_ptr.is_null() {
                ffi::rtcReleaseGeometry(geom);
                self.device.take_error()?;
                return Err(EmbreeError::Call("allocate geometry buffers"));
            }
            for (i, p) in positions.iter().enumerate() {
                vertex_ptr.add(i).write(p.to_array());
            }
            std::ptr::copy_nonoverlapping(indices.as_ptr(), index_ptr, indices.len());
            if let Some(hook) = hook {
                // The box's address is stable; the record points back to the whole hook.
                let raw = Box::into_raw(hook);
                (*raw).record.user = raw as *mut c_void;
                ffi::wisp_set_hit_filter(geom, &mut (*raw).record);
                self.hooks.push(Box::from_raw(raw));
            }
            ffi::rtcCommitGeometry(geom);
            let id = ffi::rtcAttachGeometry(self.raw, geom);
            ffi::rtcReleaseGeometry(geom);
            id
        };
        self.device.take_error()?;
        debug_assert_eq!(id as usize, self.prims.len());
        self.prims.push(prims);
        Ok(id)
    }

    /// Builds the BVH and returns the queryable scene.
    pub fn commit(mut self) -> Result<CommittedScene, EmbreeError> {
        // SAFETY: the scene is live and not yet shared with any other thread.
        unsafe {
            ffi::rtcSetSceneBuildQuality(self.raw, ffi::RTC_BUILD_QUALITY_MEDIUM);
            ffi::rtcCommitScene(self.raw);
        }
        self.device.take_error()?;
        let scene = CommittedScene {
            device: self.device.clone(),
            raw: self.raw,
            prims: std::mem::take(&mut self.prims),
            _hooks: std::mem::take(&mut self.hooks),
            // SAFETY: a pure function of the shim.
            invalid: unsafe { ffi::wisp_invalid_geometry_id() },
        };
        std::mem::forget(self);
        Ok(scene)
    }
}

impl Drop for SceneBuilder {
    fn drop(&mut self) {
        // SAFETY: `raw` came from rtcNewScene and is released once (commit forgets `self`).
        unsafe { ffi::rtcReleaseScene(self.raw) }
    }
}

/// A committed, read-only scene: closest hit and occlusion queries from any thread.
pub struct CommittedScene {
    device: Arc<DeviceInner>,
    raw: ffi::RTCScene,
    prims: Vec<PrimIds>,
    /// Kept alive (and in place) for Embree's filter callbacks; released after the scene
    /// (field order).
    #[allow(clippy::vec_box)]
    _hooks: Vec<Box<FilterHook>>,
    /// `RTC_INVALID_GEOMETRY_ID`, asked of the shim once.
    invalid: u32,
}

// SAFETY: Embree allows concurrent queries on a committed scene, and CommittedScene exposes no
// mutation.
unsafe impl Send for CommittedScene {}
// SAFETY: as above.
unsafe impl Sync for CommittedScene {}

impl Drop for CommittedScene {
    fn drop(&mut self) {
        // SAFETY: `raw` is released exactly once; the device outlives it through the Arc.
        unsafe { ffi::rtcReleaseScene(self.raw) }
    }
}

// Our Ray must be bit-compatible with RTCRay for the zero-copy stream call.
const _: () = {
    assert!(std::mem::size_of::<Ray>() == std::mem::size_of::<ffi::RTCRay>());
    assert!(std::mem::align_of::<Ray>() == std::mem::align_of::<ffi::RTCRay>());
    assert!(std::mem::offset_of!(Ray, tfar) == std::mem::offset_of!(ffi::RTCRay, tfar));
    assert!(std::mem::offset_of!(Ray, flags) == std::mem::offset_of!(ffi::RTCRay, flags));
};

/// A closest hit as Embree reports it: the backend-independent [`Hit`] and the unit geometric
/// normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmbreeHit {
    pub hit: Hit,
    pub ng: Vec3,
}

/// The 64-byte aligned `valid` mask of a 16-wide query.
#[repr(C, align(64))]
struct Valid16([i32; 16]);

impl CommittedScene {
    /// Any Embree error recorded since the last check, e.g. after a batch of queries.
    pub fn check(&self) -> Result<(), EmbreeError> {
        self.device.take_error()
    }

    /// Closest hit with Embree's geometric normal, normalised; it follows the winding like
    /// docs/design.md's `normalize((v1 - v0) x (v2 - v0))` (checked by a test).
    pub fn closest_hit(&self, ray: &Ray) -> Option<EmbreeHit> {
        let rayhit = self.intersect1(ray)?;
        let h = &rayhit.hit;
        Some(EmbreeHit {
            hit: self.hit(&rayhit),
            ng: Vec3::new(h.Ng_x, h.Ng_y, h.Ng_z).normalize_or_zero(),
        })
    }

    /// The minimal hit of a ray that hit something.
    #[inline]
    fn hit(&self, rayhit: &ffi::RTCRayHit) -> Hit {
        let h = &rayhit.hit;
        Hit {
            t: rayhit.ray.tfar,
            prim: self.prims[h.geomID as usize].soup_index(h.primID),
            u: h.u,
            v: h.v,
        }
    }

    /// `rtcIntersect1` of `ray`: Embree's ray and hit record, if the ray hit anything.
    #[inline]
    fn intersect1(&self, ray: &Ray) -> Option<ffi::RTCRayHit> {
        // SAFETY: RTCRayHit is plain old data; all-zero is valid before we fill it.
        let mut rayhit: ffi::RTCRayHit = unsafe { std::mem::zeroed() };
        let r = &mut rayhit.ray;
        (r.org_x, r.org_y, r.org_z) = (ray.org[0], ray.org[1], ray.org[2]);
        (r.dir_x, r.dir_y, r.dir_z) = (ray.dir[0], ray.dir[1], ray.dir[2]);
        r.tnear = ray.tnear;
        r.tfar = ray.tfar;
        r.mask = ray.mask;
        r.time = ray.time;
        rayhit.hit.geomID = self.invalid;
        rayhit.hit.instID[0] = self.invalid;
        // SAFETY: `rayhit` is a valid, aligned RTCRayHit and the scene is committed.
        unsafe { ffi::wisp_intersect1(self.raw, &mut rayhit) };
        (rayhit.hit.geomID != self.invalid).then_some(rayhit)
    }

    /// Closest hits of up to 16 rays through `rtcIntersect16` (coherent camera rays gain most).
    pub fn intersect16(&self, rays: &[Ray], out: &mut [Option<Hit>]) {
        assert!(rays.len() <= 16 && out.len() >= rays.len());
        let mut valid = Valid16([0; 16]);
        // SAFETY: RTCRayHit16 is plain old data; all-zero is a valid (inactive) packet.
        let mut packet: ffi::RTCRayHit16 = unsafe { std::mem::zeroed() };
        let invalid = self.invalid;
        pack16(rays, &mut valid, &mut packet.ray);
        for i in 0..rays.len() {
            packet.hit.geomID[i] = invalid;
            packet.hit.instID[0][i] = invalid;
        }
        // SAFETY: `valid` is 64-byte aligned, `packet` is a properly aligned RTCRayHit16 and the
        // scene is committed.
        unsafe { ffi::wisp_intersect16(valid.0.as_ptr(), self.raw, &mut packet) };
        for (i, o) in out.iter_mut().enumerate().take(rays.len()) {
            let h = &packet.hit;
            *o = (h.geomID[i] != invalid).then(|| Hit {
                t: packet.ray.tfar[i],
                prim: self.prims[h.geomID[i] as usize].soup_index(h.primID[i]),
                u: h.u[i],
                v: h.v[i],
            });
        }
    }

    /// Occlusion of up to 16 rays through `rtcOccluded16`; blocked rays get `tfar = -inf`.
    pub fn occluded16(&self, rays: &mut [Ray]) {
        assert!(rays.len() <= 16, "occluded16 takes at most 16 rays");
        let mut valid = Valid16([0; 16]);
        // SAFETY: RTCRay16 is plain old data; all-zero is a valid (inactive) packet.
        let mut packet: ffi::RTCRay16 = unsafe { std::mem::zeroed() };
        pack16(rays, &mut valid, &mut packet);
        // SAFETY: `valid` is 64-byte aligned, `packet` is a properly aligned RTCRay16 (bindgen
        // emits its 64-byte alignment) and the scene is committed.
        unsafe { ffi::wisp_occluded16(valid.0.as_ptr(), self.raw, &mut packet) };
        for (i, r) in rays.iter_mut().enumerate() {
            r.tfar = packet.tfar[i];
        }
    }

    /// Occlusion of many rays through Embree's stream call (a loop in Embree 4).
    pub fn occluded_stream(&self, rays: &mut [Ray]) {
        for chunk in rays.chunks_mut(u32::MAX as usize) {
            // SAFETY: Ray is layout-identical to RTCRay (checked at compile time above), the
            // slice is valid for `len` rays, and the scene is committed.
            unsafe {
                ffi::wisp_occluded1m(
                    self.raw,
                    chunk.as_mut_ptr() as *mut ffi::RTCRay,
                    chunk.len() as u32,
                )
            };
        }
    }
}

/// Writes up to 16 rays into the lanes of a packet and marks those lanes valid.
fn pack16(rays: &[Ray], valid: &mut Valid16, p: &mut ffi::RTCRay16) {
    for (i, r) in rays.iter().enumerate() {
        valid.0[i] = -1;
        p.org_x[i] = r.org[0];
        p.org_y[i] = r.org[1];
        p.org_z[i] = r.org[2];
        p.tnear[i] = r.tnear;
        p.dir_x[i] = r.dir[0];
        p.dir_y[i] = r.dir[1];
        p.dir_z[i] = r.dir[2];
        p.time[i] = r.time;
        p.tfar[i] = r.tfar;
        p.mask[i] = r.mask;
        p.id[i] = r.id;
        p.flags[i] = r.flags;
    }
}

impl Accel for CommittedScene {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.intersect1(ray).map(|rayhit| self.hit(&rayhit))
    }

    fn occluded(&self, ray: &Ray) -> bool {
        let mut r = *ray;
        // SAFETY: Ray is layout-identical to RTCRay and the scene is committed.
        unsafe { ffi::wisp_occluded1(self.raw, &mut r as *mut Ray as *mut ffi::RTCRay) };
        r.is_occluded()
    }

    fn occluded_batch(&self, rays: &mut [Ray]) {
        self.occluded_stream(rays);
    }
}
