#include "wisp_embree.h"


unsigned int wisp_invalid_geometry_id(void) { return RTC_INVALID_GEOMETRY_ID; }

/* The filter function of both query kinds: asks the geometry's wisp_hit_filter about each
 * active candidate and clears the lanes it rejects (Embree then goes on traversing). Lane i of
 * an N-wide SoA ray or hit record (N = 1 for single rays) is read as rtcore_ray.h's C++-only
 * RTCRayN_* and RTCHitN_* accessors read it: component k at float k * N + i. */
static void wisp_filter(const struct RTCFilterFunctionNArguments* args) {
  const struct wisp_hit_filter* filter = (const struct wisp_hit_filter*)args->geometryUserPtr;
  const unsigned int n = args->N;
  const float* ray = (const float*)args->ray;
  const float* hit = (const float*)args->hit;
  for (unsigned int i = 0; i < n; ++i) {
    if (args->valid[i] != -1) continue;
    const float org[3] = {ray[0 * n + i], ray[1 * n + i], ray[2 * n + i]};
    const float dir[3] = {ray[4 * n + i], ray[5 * n + i], ray[6 * n + i]};
    const unsigned int prim = ((const unsigned int*)args->hit)[5 * n + i];
    if (!filter->accepts(filter->user, prim, hit[3 * n + i], hit[4 * n + i], org, dir))
      args->valid[i] = 0;
  }
}

void wisp_set_hit_filter(RTCGeometry geometry, struct wisp_hit_filter* filter) {
  rtcSetGeometryUserData(geometry, filter);
  rtcSetGeometryIntersectFilterFunction(geometry, wisp_filter);
  rtcSetGeometryOccludedFilterFunction(geometry, wisp_filter);
}

#ifdef WISP_EMBREE4

void wisp_intersect1(RTCScene scene, struct RTCRayHit* rayhit) {
  rtcIntersect1(scene, rayhit, NULL);
}

void wisp_intersect16(const int* valid, RTCScene scene, struct RTCRayHit16* rayhit) {
  rtcIntersect16(valid, scene, rayhit, NULL);
}

void wisp_occluded1(RTCScene scene, struct RTCRay* ray) { rtcOccluded1(scene, ray, NULL); }

void wisp_occluded16(const int* valid, RTCScene scene, struct RTCRay16* rays) {
  rtcOccluded16(valid, scene, rays, NULL);
}

void wisp_occluded1m(RTCScene scene, struct RTCRay* rays, unsigned int count) {
  for (unsigned int i = 0; i < count; ++i) rtcOccluded1(scene, &rays[i], NULL);
}

#else

void wisp_intersect1(RTCScene scene, struct RTCRayHit* rayhit) {
  struct RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  rtcIntersect1(scene, &context, rayhit);
}

void wisp_intersect16(const int* valid, RTCScene scene, struct RTCRayHit16* rayhit) {
  struct RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  rtcIntersect16(valid, scene, &context, rayhit);
}

void wisp_occluded1(RTCScene scene, struct RTCRay* ray) {
  struct RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  rtcOccluded1(scene, &context, ray);
}

void wisp_occluded16(const int* valid, RTCScene scene, struct RTCRay16* rays) {
  struct RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  rtcOccluded16(valid, scene, &context, rays);
}

void wisp_occluded1m(RTCScene scene, struct RTCRay* rays, unsigned int count) {
  struct RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  /* Incoherent rays: the coherent flag halves throughput for shadow rays to scattered VPLs. */
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
  rtcOccluded1M(scene, &context, rays, count, sizeof(struct RTCRay));
}

#endif
