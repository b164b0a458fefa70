#include "wisp_embree.h"


unsigned int wisp_invalid_geometry_id(void) { return RTC_INVALID_GEOMETRY_ID; }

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
