#pragma once
// The message of the vloc::Error a callable throws, or "" if it throws none.

#include <functional>
#include <string>

#include "common/util/error.h"

namespace vloc::testing {

inline std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace vloc::testing
