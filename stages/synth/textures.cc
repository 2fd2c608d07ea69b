#include "stages/synth/textures.h"

#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/imgproc.hpp>

namespace vloc::synth {
namespace {

uint32_t HashCell(uint64_t seed, int x, int y) {
  uint64_t h = seed ^ (static_cast<uint64_t>(static_cast<uint32_t>(x)) * 0x9E3779B97F4A7C15ULL);
  h ^= static_cast<uint64_t>(static_cast<uint32_t>(y)) * 0xC2B2AE3D27D4EB4FULL;
  h ^= h >> 31;
  h *= 0xBF58476D1CE4E5B9ULL;
  h ^= h >> 29;
  return static_cast<uint32_t>(h >> 32);
}

float CellValue(uint64_t seed, int x, int y, int period) {
  x %= period;
  y %= period;
  if (x < 0) x += period;
  if (y < 0) y += period;
  return HashCell(seed, x, y) * (1.0f / 4294967296.0f);
}

float Smooth(float t) { return t * t * (3 - 2 * t); }

cv::Vec3b Shade(const cv::Vec3b& c, float f) {
  cv::Vec3b out;
  for (int i = 0; i < 3; ++i) out[i] = cv::saturate_cast<uint8_t>(c[i] * f);
  return out;
}

cv::Scalar ToScalar(const cv::Vec3b& c) { return cv::Scalar(c[0], c[1], c[2]); }

cv::Vec3b RandomColour(Random& rng, int lo, int hi) {
  return cv::Vec3b(rng.Int(lo, hi), rng.Int(lo, hi), rng.Int(lo, hi));
}

// Saturated colours for signs and posters.
cv::Vec3b VividColour(Random& rng) {
  static const cv::Vec3b kPalette[] = {
      {200, 30, 30},  {30, 120, 200}, {240, 190, 20},  {20, 150, 70}, {150, 40, 160},
      {240, 120, 20}, {20, 20, 20},   {245, 245, 240}, {0, 160, 170}, {120, 60, 20}};
  const cv::Vec3b base = kPalette[rng.Int(10)];
  return Shade(base, static_cast<float>(rng.Uniform(0.85, 1.1)));
}

std::string RandomWord(Random& rng, int min_len, int max_len) {
  static const char kLetters[] = "ABCDEFGHIJKLMNOPRSTUVWZ0123456789&";
  std::string word;
  const int n = rng.Int(min_len, max_len);
  for (int i = 0; i < n; ++i) word += kLetters[rng.Int(static_cast<int>(sizeof(kLetters)) - 1)];
  return word;
}

void DrawText(cv::Mat& image, const std::string& text, const cv::Rect& box, const cv::Vec3b& colour,
              Random& rng) {
  const int fonts[] = {cv::FONT_HERSHEY_SIMPLEX, cv::FONT_HERSHEY_DUPLEX, cv::FONT_HERSHEY_COMPLEX,
                       cv::FONT_HERSHEY_TRIPLEX};
  const int font = fonts[rng.Int(4)];
  const int thickness = std::max(1, box.height / 10);
  int baseline = 0;
  const cv::Size size = cv::getTextSize(text, font, 1.0, thickness, &baseline);
  const double scale = std::min(0.8 * box.width / std::max(1, size.width),
                                0.7 * box.height / std::max(1, size.height));
  const cv::Size scaled(static_cast<int>(size.width * scale),
                        static_cast<int>(size.height * scale));
  const cv::Point origin(box.x + (box.width - scaled.width) / 2,
                         box.y + (box.height + scaled.height) / 2);
  cv::putText(image, text, origin, font, scale, ToScalar(colour),
              std::max(1, static_cast<int>(thickness * scale)), cv::LINE_AA);
}

void DrawLogo(cv::Mat& image, const cv::Rect& box, const cv::Vec3b& colour, Random& rng) {
  const cv::Point c(box.x + box.width / 2, box.y + box.height / 2);
  const int r = std::max(2, std::min(box.width, box.height) / 2 - 1);
  switch (rng.Int(4)) {
    case 0:
      cv::circle(image, c, r, ToScalar(colour), cv::FILLED, cv::LINE_AA);
      cv::circle(image, c, r / 2, ToScalar(Shade(colour, 0.4f)), cv::FILLED, cv::LINE_AA);
      break;
    case 1: {
      std::vector<cv::Point> tri = {{c.x, c.y - r}, {c.x - r, c.y + r}, {c.x + r, c.y + r}};
      cv::fillConvexPoly(image, tri, ToScalar(colour), cv::LINE_AA);
      break;
    }
    case 2:
      cv::rectangle(image, cv::Rect(c.x - r, c.y - r, 2 * r, 2 * r), ToScalar(colour), cv::FILLED);
      cv::line(image, {c.x - r, c.y + r}, {c.x + r, c.y - r}, ToScalar(Shade(colour, 0.3f)),
               std::max(1, r / 4));
      break;
    default: {
      std::vector<cv::Point> star;
      for (int k = 0; k < 10; ++k) {
        const double a = k * M_PI / 5 - M_PI / 2, rr = k % 2 ? r * 0.45 : r;
        star.emplace_back(c.x + static_cast<int>(rr * std::cos(a)),
                          c.y + static_cast<int>(rr * std::sin(a)));
      }
      cv::fillPoly(image, std::vector<std::vector<cv::Point>>{star}, ToScalar(colour), cv::LINE_AA);
    }
  }
}

// Fills `image` with a masonry pattern (bricks or stone blocks).
void Masonry(cv::Mat& image, float tpm, double unit_w, double unit_h, double joint,
             const cv::Vec3b& base, const cv::Vec3b& mortar, float variation, uint64_t seed) {
  const double row_h = unit_h + joint, col_w = unit_w + joint;
  for (int y = 0; y < image.rows; ++y) {
    const double ym = y / tpm;
    const int row = static_cast<int>(ym / row_h);
    const bool in_joint_y = ym - row * row_h > unit_h;
    for (int x = 0; x < image.cols; ++x) {
      double xm = x / tpm + (row % 2 ? col_w / 2 : 0);
      const int col = static_cast<int>(xm / col_w);
      const bool in_joint = in_joint_y || xm - col * col_w > unit_w;
      const float grain =
          0.85f + 0.3f * FractalNoise(seed, static_cast<float>(x), static_cast<float>(y), 64, 3);
      if (in_joint) {
        image.at<cv::Vec3b>(y, x) = Shade(mortar, grain);
      } else {
        const float unit = 1.0f + variation * (CellValue(seed + 1, col, row, 1 << 20) - 0.5f);
        image.at<cv::Vec3b>(y, x) = Shade(base, unit * grain);
      }
    }
  }
}

void NoisyFill(cv::Mat& image, const cv::Vec3b& base, float contrast, float period, uint64_t seed) {
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      const float n = FractalNoise(seed, static_cast<float>(x), static_cast<float>(y), period, 5);
      image.at<cv::Vec3b>(y, x) = Shade(base, 1.0f + contrast * (n - 0.5f));
    }
  }
}

void DrawWindow(cv::Mat& image, const cv::Rect& r, const cv::Vec3b& frame, const cv::Vec3b& glass,
                bool muntins, float tpm) {
  const int f = std::max(1, static_cast<int>(0.08 * tpm));
  cv::rectangle(image, cv::Rect(r.x - f, r.y - f, r.width + 2 * f, r.height + 2 * f),
                ToScalar(frame), cv::FILLED);
  // Glass: darker at the top, a reflection band.
  for (int y = r.y; y < r.y + r.height; ++y) {
    const float t = static_cast<float>(y - r.y) / std::max(1, r.height);
    const float reflect = 0.75f + 0.5f * t;
    cv::line(image, {r.x, y}, {r.x + r.width - 1, y}, ToScalar(Shade(glass, reflect)));
  }
  if (muntins) {
    cv::line(image, {r.x + r.width / 2, r.y}, {r.x + r.width / 2, r.y + r.height}, ToScalar(frame),
             f);
    cv::line(image, {r.x, r.y + r.height / 3}, {r.x + r.width, r.y + r.height / 3}, ToScalar(frame),
             f);
  }
  // Sill.
  cv::rectangle(image, cv::Rect(r.x - 2 * f, r.y + r.height + f, r.width + 4 * f, 2 * f),
                ToScalar(Shade(frame, 0.8f)), cv::FILLED);
}

}  // namespace

float FractalNoise(uint64_t seed, float x, float y, float period, int octaves) {
  float sum = 0, amplitude = 1, norm = 0;
  int cells = 4;
  for (int o = 0; o < octaves; ++o, cells *= 2, amplitude *= 0.5f) {
    const float fx = x / period * cells, fy = y / period * cells;
    const int ix = static_cast<int>(std::floor(fx)), iy = static_cast<int>(std::floor(fy));
    const float tx = Smooth(fx - ix), ty = Smooth(fy - iy);
    const uint64_t s = seed + 0x1000 * o;
    const float a = CellValue(s, ix, iy, cells), b = CellValue(s, ix + 1, iy, cells);
    const float c = CellValue(s, ix, iy + 1, cells), d = CellValue(s, ix + 1, iy + 1, cells);
    sum += amplitude * (a + tx * (b - a) + ty * (c + tx * (d - c) - a - tx * (b - a)));
    norm += amplitude;
  }
  return sum / norm;
}

FacadeSpec RandomFacade(Random& rng, double width_m, double height_m) {
  FacadeSpec spec;
  spec.width_m = width_m;
  spec.height_m = height_m;
  spec.ground_floor_m = rng.Uniform(3.8, 4.6);
  spec.floor_m = rng.Uniform(3.0, 3.6);
  const double m = rng.Uniform();
  spec.material = m < 0.4    ? FacadeMaterial::kBrick
                  : m < 0.6  ? FacadeMaterial::kStone
                  : m < 0.85 ? FacadeMaterial::kPlaster
                             : FacadeMaterial::kConcrete;
  spec.blank = rng.Bernoulli(0.08);
  spec.shop = !spec.blank && rng.Bernoulli(0.7);
  return spec;
}

cv::Mat MakeFacade(const FacadeSpec& spec, float tpm, Random& rng) {
  const int w = std::max(8, static_cast<int>(std::lround(spec.width_m * tpm)));
  const int h = std::max(8, static_cast<int>(std::lround(spec.height_m * tpm)));
  cv::Mat image(h, w, CV_8UC3);
  const uint64_t seed = rng.Next();
  switch (spec.material) {
    case FacadeMaterial::kBrick: {
      const cv::Vec3b reds[] = {{150, 62, 45}, {170, 95, 60}, {190, 160, 110}, {120, 55, 50}};
      Masonry(image, tpm, 0.25, 0.075, 0.012, Shade(reds[rng.Int(4)], rng.Uniform(0.9, 1.1)),
              {190, 185, 175}, 0.35f, seed);
      break;
    }
    case FacadeMaterial::kStone:
      Masonry(image, tpm, rng.Uniform(0.6, 1.0), rng.Uniform(0.3, 0.45), 0.02,
              RandomColour(rng, 170, 215), {140, 135, 128}, 0.15f, seed);
      break;
    case FacadeMaterial::kPlaster: {
      const cv::Vec3b pastels[] = {
          {225, 210, 180}, {200, 215, 225}, {230, 200, 190}, {215, 220, 200}, {235, 235, 230}};
      NoisyFill(image, pastels[rng.Int(5)], spec.blank ? 0.06f : 0.14f, 0.8f * tpm, seed);
      break;
    }
    case FacadeMaterial::kConcrete: {
      NoisyFill(image, RandomColour(rng, 150, 185), 0.2f, 0.5f * tpm, seed);
      const int panel = static_cast<int>(1.5 * tpm);
      for (int x = panel; x < w; x += panel)
        cv::line(image, {x, 0}, {x, h}, cv::Scalar(110, 110, 110), 1);
      for (int y = panel; y < h; y += panel)
        cv::line(image, {0, y}, {w, y}, cv::Scalar(110, 110, 110), 1);
    }
  }
  // Cornice at the top and a band above the ground floor.
  const cv::Vec3b trim = RandomColour(rng, 190, 240);
  cv::rectangle(image, cv::Rect(0, 0, w, static_cast<int>(0.45 * tpm)), ToScalar(trim), cv::FILLED);
  cv::line(image, {0, static_cast<int>(0.45 * tpm)}, {w, static_cast<int>(0.45 * tpm)},
           ToScalar(Shade(trim, 0.6f)), std::max(1, static_cast<int>(0.05 * tpm)));
  if (spec.blank) return image;

  // Upper floors: a regular grid of identical windows (repetitive structure).
  const cv::Vec3b frame =
      rng.Bernoulli(0.5) ? cv::Vec3b(235, 235, 230) : RandomColour(rng, 40, 110);
  const cv::Vec3b glass(static_cast<uint8_t>(rng.Int(50, 80)),
                        static_cast<uint8_t>(rng.Int(65, 95)),
                        static_cast<uint8_t>(rng.Int(85, 120)));
  const double spacing = rng.Uniform(2.4, 3.4), win_w = rng.Uniform(1.0, 1.5),
               win_h = rng.Uniform(1.4, 1.9);
  const bool muntins = rng.Bernoulli(0.5);
  const int columns = std::max(1, static_cast<int>(spec.width_m / spacing));
  const double margin = (spec.width_m - columns * spacing) / 2 + spacing / 2;
  const double ground_top = spec.height_m - (spec.side ? 0.0 : spec.ground_floor_m);
  for (double floor_bottom = ground_top; floor_bottom - spec.floor_m > 0.6;
       floor_bottom -= spec.floor_m) {
    const double sill = floor_bottom - 0.9;  // window bottom 0.9 m above the floor
    for (int c = 0; c < columns; ++c) {
      const double cx = margin + c * spacing;
      const cv::Rect r(static_cast<int>((cx - win_w / 2) * tpm),
                       static_cast<int>((sill - win_h) * tpm), static_cast<int>(win_w * tpm),
                       static_cast<int>(win_h * tpm));
      if (r.y < 0.6 * tpm) continue;
      DrawWindow(image, r, frame, glass, muntins, tpm);
    }
  }
  if (spec.side) return image;

  // Ground floor: a door, and either a shop (window + sign) or plain windows.
  const double door_w = rng.Uniform(1.0, 1.6), door_h = 2.3;
  const double door_x = rng.Uniform(0.5, std::max(0.6, spec.width_m - door_w - 0.5));
  const cv::Vec3b door_colour = RandomColour(rng, 30, 120);
  cv::rectangle(
      image,
      cv::Rect(static_cast<int>(door_x * tpm), static_cast<int>((spec.height_m - door_h) * tpm),
               static_cast<int>(door_w * tpm), static_cast<int>(door_h * tpm)),
      ToScalar(door_colour), cv::FILLED);
  cv::circle(image,
             {static_cast<int>((door_x + door_w * 0.85) * tpm),
              static_cast<int>((spec.height_m - 1.1) * tpm)},
             std::max(1, static_cast<int>(0.05 * tpm)), cv::Scalar(200, 180, 60), cv::FILLED);
  if (spec.shop) {
    const double band_top = spec.height_m - spec.ground_floor_m + 0.25,
                 band_h = rng.Uniform(0.7, 1.0);
    const cv::Vec3b sign_colour = VividColour(rng);
    const cv::Rect band(static_cast<int>(0.3 * tpm), static_cast<int>(band_top * tpm),
                        static_cast<int>((spec.width_m - 0.6) * tpm),
                        static_cast<int>(band_h * tpm));
    cv::rectangle(image, band, ToScalar(sign_colour), cv::FILLED);
    cv::Vec3b text_colour = VividColour(rng);
    if (cv::norm(cv::Vec3f(text_colour) - cv::Vec3f(sign_colour)) < 120)
      text_colour = Shade(sign_colour, 0.2f);
    const int logo = band.height;
    DrawLogo(image, cv::Rect(band.x + logo / 4, band.y + 1, logo - 2, logo - 2), text_colour, rng);
    DrawText(image, RandomWord(rng, 4, 9),
             cv::Rect(band.x + logo + 2, band.y, band.width - logo - 4, band.height), text_colour,
             rng);
    // Shop window beside the door.
    const double shop_top = band_top + band_h + 0.2;
    const double left = door_x > spec.width_m / 2 ? 0.5 : door_x + door_w + 0.4;
    const double right = door_x > spec.width_m / 2 ? door_x - 0.4 : spec.width_m - 0.5;
    if (right - left > 1.0) {
      const cv::Rect shop(static_cast<int>(left * tpm), static_cast<int>(shop_top * tpm),
                          static_cast<int>((right - left) * tpm),
                          static_cast<int>((spec.height_m - 0.5 - shop_top) * tpm));
      DrawWindow(image, shop, Shade(sign_colour, 0.5f), glass, false, tpm);
      // Goods behind the glass: a few coloured shapes.
      for (int k = 0; k < 4; ++k) {
        const int gx = shop.x + rng.Int(std::max(1, shop.width - 4)),
                  gy = shop.y + shop.height / 2 + rng.Int(std::max(1, shop.height / 2 - 2));
        cv::circle(image, {gx, gy}, std::max(1, static_cast<int>(rng.Uniform(0.1, 0.25) * tpm)),
                   ToScalar(VividColour(rng)), cv::FILLED, cv::LINE_AA);
      }
    }
  } else {
    const double sill = spec.height_m - 1.0;
    for (int c = 0; c < columns; ++c) {
      const double cx = margin + c * spacing;
      if (std::abs(cx - (door_x + door_w / 2)) < spacing * 0.6) continue;
      DrawWindow(
          image,
          cv::Rect(static_cast<int>((cx - win_w / 2) * tpm), static_cast<int>((sill - win_h) * tpm),
                   static_cast<int>(win_w * tpm), static_cast<int>(win_h * tpm)),
          frame, glass, muntins, tpm);
    }
    // A house number plate beside the door.
    const cv::Rect plate(static_cast<int>((door_x + door_w + 0.15) * tpm),
                         static_cast<int>((spec.height_m - 2.2) * tpm), static_cast<int>(0.5 * tpm),
                         static_cast<int>(0.3 * tpm));
    if (plate.x + plate.width < w) {
      cv::rectangle(image, plate, cv::Scalar(30, 60, 140), cv::FILLED);
      DrawText(image, std::to_string(rng.Int(1, 250)), plate, {245, 245, 245}, rng);
    }
  }
  return image;
}

cv::Mat MakeAsphalt(int size, Random& rng) {
  cv::Mat image(size, size, CV_8UC3);
  const uint64_t seed = rng.Next();
  const uint8_t base = static_cast<uint8_t>(rng.Int(70, 95));
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const float coarse = FractalNoise(seed, static_cast<float>(x), static_cast<float>(y),
                                        static_cast<float>(size), 3);
      const float fine = CellValue(seed + 7, x, y, size);
      image.at<cv::Vec3b>(y, x) =
          Shade(cv::Vec3b(base, base, base + 4), 0.75f + 0.35f * coarse + 0.25f * fine);
    }
  }
  return image;
}

cv::Mat MakePaving(int size, float tpm, Random& rng) {
  cv::Mat image(size, size, CV_8UC3);
  Masonry(image, tpm, 0.4, 0.4, 0.02, RandomColour(rng, 150, 190), {100, 100, 95}, 0.2f,
          rng.Next());
  return image;
}

cv::Mat MakePlaster(int size, const cv::Vec3b& colour, float contrast, Random& rng) {
  cv::Mat image(size, size, CV_8UC3);
  NoisyFill(image, colour, contrast, static_cast<float>(size), rng.Next());
  return image;
}

cv::Mat MakeCarpet(int size, Random& rng) {
  cv::Mat image(size, size, CV_8UC3);
  const cv::Vec3b base = RandomColour(rng, 60, 140);
  const uint64_t seed = rng.Next();
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const float n = FractalNoise(seed, static_cast<float>(x), static_cast<float>(y),
                                   static_cast<float>(size), 4);
      const float fleck = CellValue(seed + 3, x, y, size) > 0.93f ? 1.3f : 1.0f;
      image.at<cv::Vec3b>(y, x) = Shade(base, (0.8f + 0.4f * n) * fleck);
    }
  }
  return image;
}

cv::Mat MakeWood(int size, Random& rng) {
  cv::Mat image(size, size, CV_8UC3);
  const cv::Vec3b base(static_cast<uint8_t>(rng.Int(140, 190)),
                       static_cast<uint8_t>(rng.Int(90, 120)),
                       static_cast<uint8_t>(rng.Int(50, 70)));
  const uint64_t seed = rng.Next();
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const float n =
          FractalNoise(seed, x * 0.1f, static_cast<float>(y), static_cast<float>(size), 4);
      const float grain = 0.5f + 0.5f * std::sin(static_cast<float>(y) * 0.8f + 6.0f * n);
      image.at<cv::Vec3b>(y, x) = Shade(base, 0.8f + 0.3f * grain);
    }
  }
  return image;
}

cv::Mat MakeCeiling(int size, float tpm, Random& rng) {
  cv::Mat image(size, size, CV_8UC3);
  Masonry(image, tpm, 0.6, 0.6, 0.015, {230, 230, 225}, {170, 170, 165}, 0.03f, rng.Next());
  return image;
}

cv::Mat MakePoster(int width, int height, Random& rng) {
  cv::Mat image(height, width, CV_8UC3, ToScalar(VividColour(rng)));
  const int shapes = rng.Int(6, 14);
  for (int i = 0; i < shapes; ++i) {
    const cv::Point c(rng.Int(width), rng.Int(height));
    const int r = rng.Int(std::max(2, std::min(width, height) / 16),
                          std::max(3, std::min(width, height) / 4));
    const cv::Scalar colour = ToScalar(VividColour(rng));
    switch (rng.Int(3)) {
      case 0:
        cv::circle(image, c, r, colour, cv::FILLED, cv::LINE_AA);
        break;
      case 1:
        cv::rectangle(image, cv::Rect(c.x - r, c.y - r / 2, 2 * r, r), colour, cv::FILLED);
        break;
      default:
        cv::line(image, c, {rng.Int(width), rng.Int(height)}, colour, std::max(1, r / 4),
                 cv::LINE_AA);
    }
  }
  const int lines = rng.Int(1, 3);
  for (int i = 0; i < lines; ++i) {
    const int lh = height / 8;
    DrawText(image, RandomWord(rng, 3, 8),
             cv::Rect(width / 10, height / 10 + i * lh * 2, width * 8 / 10, lh), VividColour(rng),
             rng);
  }
  cv::rectangle(image, cv::Rect(0, 0, width, height), cv::Scalar(30, 30, 30),
                std::max(1, width / 60));
  return image;
}

cv::Mat MakeWhiteboard(int width, int height, Random& rng) {
  cv::Mat image(height, width, CV_8UC3, cv::Scalar(242, 244, 244));
  const cv::Vec3b markers[4] = {{30, 30, 30}, {150, 40, 20}, {30, 40, 170}, {30, 120, 40}};
  const int strokes = rng.Int(4, 9);
  for (int i = 0; i < strokes; ++i) {  // random-walk polylines: diagrams and arrows
    std::vector<cv::Point> pts = {{rng.Int(width), rng.Int(height)}};
    const int n = rng.Int(3, 9);
    for (int k = 0; k < n; ++k) {
      const cv::Point& last = pts.back();
      pts.push_back({std::clamp(last.x + rng.Int(-width / 5, width / 5), 0, width - 1),
                     std::clamp(last.y + rng.Int(-height / 5, height / 5), 0, height - 1)});
    }
    cv::polylines(image, pts, false, ToScalar(markers[rng.Int(4)]), std::max(1, width / 120),
                  cv::LINE_AA);
  }
  const int boxes = rng.Int(1, 4);
  for (int i = 0; i < boxes; ++i) {
    const int w = rng.Int(width / 8, width / 3), h = rng.Int(height / 10, height / 4);
    cv::rectangle(image,
                  cv::Rect(rng.Int(std::max(1, width - w)), rng.Int(std::max(1, height - h)), w, h),
                  ToScalar(markers[rng.Int(4)]), std::max(1, width / 150), cv::LINE_AA);
  }
  const int lines = rng.Int(2, 5);
  for (int i = 0; i < lines; ++i) {
    const int lh = height / 10;
    DrawText(image, RandomWord(rng, 3, 9),
             cv::Rect(rng.Int(width / 10, width / 3), rng.Int(height - lh), width / 2, lh),
             markers[rng.Int(4)], rng);
  }
  cv::rectangle(image, cv::Rect(0, 0, width, height), cv::Scalar(175, 178, 182),
                std::max(2, width / 50));
  return image;
}

cv::Mat MakeDoor(int width, int height, Random& rng) {
  cv::Mat image = MakeWood(std::max(width, height), rng)(cv::Rect(0, 0, width, height)).clone();
  const int m = std::max(1, width / 8);
  const int panels = rng.Int(2, 3);
  const int ph = (height - (panels + 1) * m) / panels;
  for (int p = 0; p < panels; ++p) {
    cv::rectangle(image, cv::Rect(m, m + p * (ph + m), width - 2 * m, ph), cv::Scalar(60, 40, 25),
                  std::max(1, m / 3));
  }
  cv::rectangle(image, cv::Rect(0, 0, width, height), cv::Scalar(235, 235, 230),
                std::max(1, m / 2));
  cv::circle(image, {width - 2 * m, height / 2}, std::max(1, m / 2), cv::Scalar(210, 190, 80),
             cv::FILLED);
  return image;
}

}  // namespace vloc::synth
