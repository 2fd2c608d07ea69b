#pragma once
// WGS84 latitude/longitude/altitude <-> UTM with GeographicLib (exact Kruger series, 5 nm
// accuracy within a zone), and the dataset origin that keeps metric coordinates small
// (docs/ARCHITECTURE.md, "Geo frame"): local = (easting - E0, northing - N0, altitude - A0), i.e.
// an x-east, y-north, z-up frame in metres. COLMAP is unstable with raw UTM magnitudes. The axes
// are UTM grid axes: true north differs from grid north by the meridian convergence (up to ~1-3 deg
// at zone edges), which matters for heading priors.

#include <string>

#include <Eigen/Core>

namespace vloc {

struct LatLonAlt {
  double latitude_deg = 0;   // WGS84, north positive, [-90, 90]
  double longitude_deg = 0;  // WGS84, east positive, [-180, 180]
  double altitude_m = 0;     // height above the ellipsoid
};

struct UtmCoordinate {
  int zone = 0;          // 1..60
  bool northern = true;  // hemisphere; southern northings carry the 10,000 km false northing
  double easting_m = 0;
  double northing_m = 0;
};

// Throws Error for latitudes outside UTM's [-80, 84] band or non-finite input.
// `zone` = 0 picks the standard zone; 1..60 forces one (points near a zone border).
UtmCoordinate UtmFromWgs84(double latitude_deg, double longitude_deg, int zone = 0);
// Inverse; throws Error for an invalid zone.
LatLonAlt Wgs84FromUtm(const UtmCoordinate& utm, double altitude_m = 0);
// "10N 551234.56 4182345.67".
std::string ToString(const UtmCoordinate& utm);

// The origin of a dataset's local metric frame, recorded with the dataset.
struct GeoOrigin {
  int zone = 0;
  bool northern = true;
  double easting_m = 0;
  double northing_m = 0;
  double altitude_m = 0;

  // Origin at a WGS84 point (its standard UTM zone).
  static GeoOrigin FromWgs84(const LatLonAlt& point);
  // WGS84 -> local frame. Points of another zone are projected into the origin's zone, so a
  // dataset straddling a border stays one continuous frame.
  Eigen::Vector3d LocalFromWgs84(const LatLonAlt& point) const;
  LatLonAlt Wgs84FromLocal(const Eigen::Vector3d& local) const;
  // UTM (any hemisphere, same zone) -> local.
  Eigen::Vector3d LocalFromUtm(const UtmCoordinate& utm, double point_altitude_m) const;
  UtmCoordinate UtmFromLocal(const Eigen::Vector3d& local) const;
};

}  // namespace vloc
