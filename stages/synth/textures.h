#pragma once
// Procedural textures for the synthetic city and building (thesis Sec. 1.2.5, 3.2, 4.2: the
// difficulties localization meets in real data): facades of brick, stone, plaster or concrete
// with rows of identical windows (repetitive structure), doors and shop signs with distinct
// graphics (discriminative), large weakly textured walls; asphalt, paving; indoor plaster,
// carpet, wood, posters. All seeded: the same Random state gives the same pixels.
//
// Textures are CV_8UC3 RGB at a given density (texels per metre) and cover the surface once
// (facades, posters) or tile (ground, walls).

#include <opencv2/core.hpp>

#include "common/util/random.h"

namespace vloc::synth {

// Smooth value noise in [0, 1] with `octaves` octaves, wrapping with period `period` texels
// (so tiled textures have no seams). Deterministic in (seed, x, y).
float FractalNoise(uint64_t seed, float x, float y, float period, int octaves);

enum class FacadeMaterial { kBrick, kStone, kPlaster, kConcrete };

struct FacadeSpec {
  double width_m = 12, height_m = 15;
  double ground_floor_m = 4.2, floor_m = 3.3;
  FacadeMaterial material = FacadeMaterial::kBrick;
  bool blank = false;  // a weakly textured wall: no windows, low contrast
  bool shop = true;    // ground floor shop window and sign
  bool side = false;   // side facade: windows only, no shop, no door
};

// A random facade specification for a building of the given size.
FacadeSpec RandomFacade(Random& rng, double width_m, double height_m);
cv::Mat MakeFacade(const FacadeSpec& spec, float texels_per_metre, Random& rng);

// Tileable ground and wall textures, `size` x `size` texels.
cv::Mat MakeAsphalt(int size, Random& rng);
cv::Mat MakePaving(int size, float texels_per_metre, Random& rng);
cv::Mat MakePlaster(int size, const cv::Vec3b& colour, float contrast, Random& rng);
cv::Mat MakeCarpet(int size, Random& rng);
cv::Mat MakeWood(int size, Random& rng);
cv::Mat MakeCeiling(int size, float texels_per_metre, Random& rng);
// A unique picture: poster, painting or notice board, `width` x `height` texels.
cv::Mat MakePoster(int width, int height, Random& rng);
// A whiteboard with a room's own writing: handwritten-like strokes, words and boxes in marker
// colours on white, in an aluminium frame, `width` x `height` texels.
cv::Mat MakeWhiteboard(int width, int height, Random& rng);
// A door leaf with frame and handle.
cv::Mat MakeDoor(int width, int height, Random& rng);

}  // namespace vloc::synth
