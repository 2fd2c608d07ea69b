#include "common/geo/utm.h"

#include <gtest/gtest.h>

#include "common/util/error.h"

namespace vloc {
namespace {

// Published reference values.
TEST(Utm, GeographicLibDocumentationExample) {
  // GeographicLib's UTMUPS/GeoConvert example: Baghdad, 33.3N 44.4E -> 38n 444140.54 3684706.36.
  const UtmCoordinate utm = UtmFromWgs84(33.3, 44.4);
  EXPECT_EQ(utm.zone, 38);
  EXPECT_TRUE(utm.northern);
  EXPECT_NEAR(utm.easting_m, 444140.54, 0.005);
  EXPECT_NEAR(utm.northing_m, 3684706.36, 0.005);
}

TEST(Utm, IndependentImplementationExample) {
  // AGI STK "Convert MapGridPoint" documentation: LatLon 33.5 74.75 -> 43S 476779 3706747
  // (S is the latitude band; metres rounded).
  const UtmCoordinate utm = UtmFromWgs84(33.5, 74.75);
  EXPECT_EQ(utm.zone, 43);
  EXPECT_TRUE(utm.northern);
  EXPECT_NEAR(utm.easting_m, 476779, 1.0);
  EXPECT_NEAR(utm.northing_m, 3706747, 1.0);
}

TEST(Utm, DefinitionCentralMeridianAndEquator) {
  // On a zone's central meridian the easting is the 500 km false easting; on the equator the
  // northing is 0 (north) or the 10,000 km false northing (south).
  const UtmCoordinate north = UtmFromWgs84(0.0, -177.0);
  EXPECT_EQ(north.zone, 1);
  EXPECT_NEAR(north.easting_m, 500000.0, 1e-6);
  EXPECT_NEAR(north.northing_m, 0.0, 1e-6);
  const UtmCoordinate south = UtmFromWgs84(-1e-9, 3.0);
  EXPECT_EQ(south.zone, 31);
  EXPECT_FALSE(south.northern);
  EXPECT_NEAR(south.northing_m, 10000000.0, 1e-3);
}

TEST(Utm, RoundTrip) {
  for (double lat : {-79.0, -33.9, 0.1, 37.7749, 50.7753, 83.9}) {
    for (double lon : {-179.9, -122.4194, 6.0838, 139.7}) {
      const UtmCoordinate utm = UtmFromWgs84(lat, lon);
      const LatLonAlt back = Wgs84FromUtm(utm, 12.5);
      EXPECT_NEAR(back.latitude_deg, lat, 1e-9);
      EXPECT_NEAR(back.longitude_deg, lon, 1e-9);
      EXPECT_EQ(back.altitude_m, 12.5);
    }
  }
}

TEST(Utm, RejectsOutOfDomain) {
  EXPECT_THROW(UtmFromWgs84(85.0, 0.0), Error);
  EXPECT_THROW(UtmFromWgs84(NAN, 0.0), Error);
  EXPECT_THROW(UtmFromWgs84(10.0, 200.0), Error);
  EXPECT_THROW(Wgs84FromUtm({0, true, 500000, 0}), Error);
}

TEST(GeoOrigin, LocalFrameIsEastNorthUpMetres) {
  // San Francisco.
  const GeoOrigin origin = GeoOrigin::FromWgs84({37.7749, -122.4194, 10.0});
  EXPECT_EQ(origin.zone, 10);
  const Eigen::Vector3d zero = origin.LocalFromWgs84({37.7749, -122.4194, 10.0});
  EXPECT_LT(zero.norm(), 1e-6);
  // ~0.001 deg north is ~111 m north. The frame's axes are UTM grid axes: true north is
  // rotated from grid north by the meridian convergence gamma = atan(tan(dlon) sin(lat)),
  // 0.356 deg here (0.58 deg east of zone 10's central meridian), so x = -111 m * sin(gamma).
  const Eigen::Vector3d north = origin.LocalFromWgs84({37.7759, -122.4194, 15.0});
  EXPECT_NEAR(north.y(), 111.0, 0.5);
  const double gamma =
      std::atan(std::tan((-122.4194 + 123.0) * M_PI / 180) * std::sin(37.7754 * M_PI / 180));
  EXPECT_NEAR(north.x(), -north.y() * std::sin(gamma), 0.01);
  EXPECT_DOUBLE_EQ(north.z(), 5.0);
  const LatLonAlt back = origin.Wgs84FromLocal(north);
  EXPECT_NEAR(back.latitude_deg, 37.7759, 1e-10);
  EXPECT_NEAR(back.longitude_deg, -122.4194, 1e-10);
  EXPECT_NEAR(back.altitude_m, 15.0, 1e-9);
}

TEST(GeoOrigin, ContinuousAcrossZoneBorderAndEquator) {
  const GeoOrigin origin = GeoOrigin::FromWgs84({0.0005, 5.999, 0});       // zone 31, north
  const Eigen::Vector3d east = origin.LocalFromWgs84({0.0005, 6.001, 0});  // zone 32 point
  EXPECT_NEAR(east.x(), 222.6, 1.0);
  const Eigen::Vector3d south = origin.LocalFromWgs84({-0.0005, 5.999, 0});  // southern
  EXPECT_NEAR(south.y(), -110.6, 1.0);
  const LatLonAlt back = origin.Wgs84FromLocal(south);
  EXPECT_NEAR(back.latitude_deg, -0.0005, 1e-10);
}

}  // namespace
}  // namespace vloc
