// Errors from the Cyclone DDS C API become exceptions that name the call that failed.
#pragma once

#include <dds/dds.h>

#include <stdexcept>
#include <string>

namespace armpc::dds {

class Error : public std::runtime_error {
 public:
  // A dds_* call returned a negative return code.
  Error(const char* call, dds_return_t code);
  // A wrapper-level failure that has no return code (code() is DDS_RETCODE_ERROR).
  Error(const char* call, const std::string& what);

  const std::string& call() const noexcept { return call_; }
  dds_return_t code() const noexcept { return code_; }

 private:
  std::string call_;
  dds_return_t code_;
};

// Throws Error when rc is negative; returns rc otherwise (entity handles are positive
// return values, so this also checks dds_create_*).
inline dds_return_t check(dds_return_t rc, const char* call) {
  if (rc < 0) {
    throw Error(call, rc);
  }
  return rc;
}

}  // namespace armpc::dds
