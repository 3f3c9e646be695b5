// A small, strict command-line parser for the verbs of `motionsearch`, the
// servers and the tools:
// "--name value", "--name=value", boolean "--name", repeatable flags, and
// positional arguments. Unknown flags and missing values are errors.
#ifndef MOTIONSEARCH_COMMON_UTIL_FLAGS_H_
#define MOTIONSEARCH_COMMON_UTIL_FLAGS_H_

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace motionsearch::flags {

struct FlagSpec {
  std::string name;  // without the dashes
  std::string value_name;  // "" for a boolean flag
  std::string help;
};

struct VerbSpec {
  // The verb; or a program of its own, named "motionsearch-..." (a server).
  std::string name;
  std::string usage;    // after "motionsearch VERB"
  std::string summary;  // one paragraph
  std::vector<FlagSpec> flags;

  // What a user types: "motionsearch query", or "motionsearch-shard".
  std::string Command() const;
};

class Args {
 public:
  // argv excludes the program and verb. "--help" (or "-h") anywhere sets help().
  static absl::StatusOr<Args> Parse(const VerbSpec& spec, const std::vector<std::string>& argv);

  bool help() const { return help_; }
  bool Has(const std::string& name) const { return values_.count(name) > 0; }
  // The last value given, or nullopt.
  std::optional<std::string> Get(const std::string& name) const;
  const std::vector<std::string>& GetAll(const std::string& name) const;
  const std::vector<std::string>& positional() const { return positional_; }

 private:
  bool help_ = false;
  std::map<std::string, std::vector<std::string>> values_;
  std::vector<std::string> positional_;
};

// The verb's --help text.
std::string HelpText(const VerbSpec& spec);

// What every command does first: parses `argv`; prints the help text for
// --help (exit code 0); reports a parse error, or a positional argument
// when `allow_positional` is false, as "COMMAND: message" on stderr (exit
// code 2). Returns the arguments to go on with, or nullopt with the code to
// exit with in `exit_code`.
std::optional<Args> ParseOrExit(const VerbSpec& spec, const std::vector<std::string>& argv, int* exit_code,
                                bool allow_positional = false);

// How a program reports an error it stops on: "PROGRAM: message" on stderr,
// then the exit code given back, as in `return Fail("--x is required", 2);`
// with `constexpr flags::Failure Fail{"motionsearch query"};`.
struct Failure {
  absl::string_view program;
  int operator()(absl::string_view message, int code = 1) const;
};

}  // namespace motionsearch::flags

#endif  // MOTIONSEARCH_COMMON_UTIL_FLAGS_H_
