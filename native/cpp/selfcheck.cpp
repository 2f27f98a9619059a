// Import-time Embree ABI self-check and runtime report. Inside Blender, Blender's own Embree
// serves our rtc* symbols (global-scope interposition), so the layout must be verified at import.
#include <dlfcn.h>
#include <embree4/rtcore.h>
#include <string>
#include "selfcheck.h"

// Keep the glibc floor low: bind dladdr to its oldest version.
__asm__(".symver dladdr,dladdr@GLIBC_2.2.5");

namespace vxpg {

SelfCheck abi_selfcheck() {
  SelfCheck r;
  r.header_version = RTC_VERSION;
  RTCDevice dev = rtcNewDevice(nullptr);
  if (!dev) return r;
  r.runtime_version = int(rtcGetDeviceProperty(dev, RTC_DEVICE_PROPERTY_VERSION));
  r.ray8 = rtcGetDeviceProperty(dev, RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED) != 0;
  r.ray16 = rtcGetDeviceProperty(dev, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED) != 0;
  r.packet_width = r.ray16 ? 16 : (r.ray8 ? 8 : 4);
  RTCScene s = rtcNewScene(dev);
  RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
  float* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12, 3));
  unsigned* idx = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, 1));
  const float tri[9] = {-1, -1, 1, 1, -1, 1, 0, 1, 1};
  for (int i = 0; i < 9; ++i) v[i] = tri[i];
  idx[0] = 0;
  idx[1] = 1;
  idx[2] = 2;
  rtcCommitGeometry(g);
  rtcAttachGeometry(s, g);
  rtcReleaseGeometry(g);
  rtcCommitScene(s);
  struct Probe {
    RTCRayHit rh;
    unsigned canary[4];
  } p;
  for (unsigned& c : p.canary) c = 0xDEADBEEFu;
  p.rh.ray.org_x = 0;
  p.rh.ray.org_y = 0;
  p.rh.ray.org_z = 0;
  p.rh.ray.dir_x = 0;
  p.rh.ray.dir_y = 0;
  p.rh.ray.dir_z = 1;
  p.rh.ray.tnear = 0;
  p.rh.ray.tfar = 1e30f;
  p.rh.ray.mask = 0xFFFFFFFFu;
  p.rh.ray.flags = 0;
  p.rh.ray.time = 0;
  p.rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  p.rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(s, &p.rh, nullptr);
  r.hit_ok = p.rh.hit.geomID == 0 && std::fabs(p.rh.ray.tfar - 1.0f) < 1e-5f;
  r.canary_intact = true;
  for (unsigned c : p.canary) r.canary_intact = r.canary_intact && c == 0xDEADBEEFu;
  rtcReleaseScene(s);
  rtcReleaseDevice(dev);
  Dl_info info;
  if (dladdr(reinterpret_cast<void*>(&rtcNewDevice), &info) && info.dli_fname) r.library_file = info.dli_fname;
  r.ok = r.hit_ok && r.canary_intact && r.runtime_version / 10000 == RTC_VERSION_MAJOR &&
         r.runtime_version / 100 >= RTC_VERSION / 100;
  return r;
}

}  // namespace vxpg
