/* The Embree API surface wisp uses, for bindgen, plus a small shim that hides the differences
 * between Embree 3 and Embree 4 (intersection context vs. optional arguments, Embree 4's missing
 * stream call) and provides what bindgen cannot see (static-inline initialisers, macros). */
#ifndef WISP_EMBREE_H
#define WISP_EMBREE_H

#ifdef WISP_EMBREE4
#include <embree4/rtcore.h>
#else
#include <embree3/rtcore.h>
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* RTC_INVALID_GEOMETRY_ID, a macro with a cast that bindgen does not emit. */
unsigned int wisp_invalid_geometry_id(void);

/* Closest hit of one ray; fills rayhit->hit and rayhit->ray.tfar. */
void wisp_intersect1(RTCScene scene, struct RTCRayHit* rayhit);

/* Closest hits of up to 16 rays in SoA layout; `valid` must be 64-byte aligned (-1 = active). */
void wisp_intersect16(const int* valid, RTCScene scene, struct RTCRayHit16* rayhit);

/* Occlusion of one ray: ray->tfar becomes -inf when the ray is blocked. */
void wisp_occluded1(RTCScene scene, struct RTCRay* ray);

/* Occlusion of up to 16 rays in SoA layout; `valid` must be 64-byte aligned (-1 = active). */
void wisp_occluded16(const int* valid, RTCScene scene, struct RTCRay16* rays);

/* Occlusion of `count` rays stored as an array of RTCRay (a stream in Embree 3; a loop over
 * rtcOccluded1 in Embree 4, which has no stream API). */
void wisp_occluded1m(RTCScene scene, struct RTCRay* rays, unsigned int count);

/* A hit filter: nonzero if the candidate hit of the ray (org, dir) on triangle `prim` of the
 * geometry at barycentrics (u, v) counts. `user` is the filter's own pointer. */
typedef int (*wisp_hit_filter_fn)(void* user, unsigned int prim, float u, float v,
                                  const float* org, const float* dir);

/* What a filtered geometry's user data points to. */
struct wisp_hit_filter {
  wisp_hit_filter_fn accepts;
  void* user;
};

/* Makes `filter` decide every candidate hit on `geometry`, in closest-hit and occlusion
 * queries (Embree's intersect and occluded filter functions); `filter` must outlive the
 * scene the geometry is attached to. Call before rtcCommitGeometry. */
void wisp_set_hit_filter(RTCGeometry geometry, struct wisp_hit_filter* filter);

#ifdef __cplusplus
}
#endif

#endif
