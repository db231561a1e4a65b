#include "dds/error.hpp"

namespace armpc::dds {

Error::Error(const char* call, dds_return_t code)
    : std::runtime_error(std::string(call) + ": " + dds_strretcode(code)), call_(call), code_(code) {}

Error::Error(const char* call, const std::string& what)
    : std::runtime_error(std::string(call) + ": " + what), call_(call), code_(DDS_RETCODE_ERROR) {}

}  // namespace armpc::dds
