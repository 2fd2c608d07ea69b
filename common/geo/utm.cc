#include "common/geo/utm.h"

#include <cmath>
#include <cstdio>

#include <GeographicLib/UTMUPS.hpp>

#include "common/util/error.h"

namespace vloc {
namespace {

constexpr double kFalseNorthingSouth = 10000000.0;

void CheckZone(int zone) {
  if (zone < 1 || zone > 60) throw Error("invalid UTM zone " + std::to_string(zone));
}

}  // namespace

UtmCoordinate UtmFromWgs84(double latitude_deg, double longitude_deg, int zone) {
  if (!std::isfinite(latitude_deg) || !std::isfinite(longitude_deg) || latitude_deg < -80 ||
      latitude_deg > 84 || longitude_deg < -180 || longitude_deg > 180) {
    char buffer[96];
    std::snprintf(buffer, sizeof(buffer), "lat %.9g lon %.9g is outside UTM's domain", latitude_deg,
                  longitude_deg);
    throw Error(buffer);
  }
  if (zone != 0) CheckZone(zone);
  UtmCoordinate utm;
  try {
    GeographicLib::UTMUPS::Forward(latitude_deg, longitude_deg, utm.zone, utm.northern,
                                   utm.easting_m, utm.northing_m,
                                   zone == 0 ? GeographicLib::UTMUPS::STANDARD : zone);
  } catch (const GeographicLib::GeographicErr& e) {
    throw Error(std::string("UTM conversion failed: ") + e.what());
  }
  return utm;
}

LatLonAlt Wgs84FromUtm(const UtmCoordinate& utm, double altitude_m) {
  CheckZone(utm.zone);
  LatLonAlt point;
  point.altitude_m = altitude_m;
  try {
    GeographicLib::UTMUPS::Reverse(utm.zone, utm.northern, utm.easting_m, utm.northing_m,
                                   point.latitude_deg, point.longitude_deg);
  } catch (const GeographicLib::GeographicErr& e) {
    throw Error(std::string("UTM conversion failed: ") + e.what());
  }
  return point;
}

std::string ToString(const UtmCoordinate& utm) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%d%c %.2f %.2f", utm.zone, utm.northern ? 'N' : 'S',
                utm.easting_m, utm.northing_m);
  return buffer;
}

GeoOrigin GeoOrigin::FromWgs84(const LatLonAlt& point) {
  const UtmCoordinate utm = UtmFromWgs84(point.latitude_deg, point.longitude_deg);
  return GeoOrigin{utm.zone, utm.northern, utm.easting_m, utm.northing_m, point.altitude_m};
}

Eigen::Vector3d GeoOrigin::LocalFromUtm(const UtmCoordinate& utm, double point_altitude_m) const {
  if (utm.zone != zone) {
    throw Error("UTM zone " + std::to_string(utm.zone) + " differs from the origin's zone " +
                std::to_string(zone));
  }
  double northing = utm.northing_m;
  if (utm.northern != northern) northing += northern ? -kFalseNorthingSouth : kFalseNorthingSouth;
  return {utm.easting_m - easting_m, northing - northing_m, point_altitude_m - altitude_m};
}

Eigen::Vector3d GeoOrigin::LocalFromWgs84(const LatLonAlt& point) const {
  return LocalFromUtm(UtmFromWgs84(point.latitude_deg, point.longitude_deg, zone),
                      point.altitude_m);
}

UtmCoordinate GeoOrigin::UtmFromLocal(const Eigen::Vector3d& local) const {
  UtmCoordinate utm{zone, northern, local.x() + easting_m, local.y() + northing_m};
  if (northern && utm.northing_m < 0) {
    utm.northern = false;
    utm.northing_m += kFalseNorthingSouth;
  } else if (!northern && utm.northing_m >= kFalseNorthingSouth) {
    utm.northern = true;
    utm.northing_m -= kFalseNorthingSouth;
  }
  return utm;
}

LatLonAlt GeoOrigin::Wgs84FromLocal(const Eigen::Vector3d& local) const {
  return Wgs84FromUtm(UtmFromLocal(local), local.z() + altitude_m);
}

}  // namespace vloc
