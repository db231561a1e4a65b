// The `armpc` tool run as a user runs it: one command line, its exit status and its output
// (stdout and stderr together).
#pragma once

#include <array>
#include <cstdio>
#include <string>
#include <sys/wait.h>

namespace armpc::testing {

struct ToolRun {
  int status = -1;
  std::string output;
};

inline ToolRun run_armpc_tool(const std::string& args) {
  const std::string cmd = std::string(ARMPC_BINARY_DIR) + "/clients/armpc/armpc " + args + " 2>&1";
  ToolRun r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf{};
  while (fgets(buf.data(), buf.size(), p)) r.output += buf.data();
  const int st = pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

}  // namespace armpc::testing
