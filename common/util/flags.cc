#include "common/util/flags.h"

#include <cstdio>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace motionsearch::flags {
namespace {

const FlagSpec* FindFlag(const VerbSpec& spec, const std::string& name) {
  for (const FlagSpec& f : spec.flags) {
    if (f.name == name) return &f;
  }
  return nullptr;
}

}  // namespace

std::string VerbSpec::Command() const {
  return absl::StartsWith(name, "motionsearch-") ? name : absl::StrCat("motionsearch ", name);
}

absl::StatusOr<Args> Args::Parse(const VerbSpec& spec, const std::vector<std::string>& argv) {
  Args args;
  bool only_positional = false;
  for (size_t i = 0; i < argv.size(); ++i) {
    const std::string& a = argv[i];
    if (a == "-h" && !only_positional) {
      args.help_ = true;
      continue;
    }
    if (only_positional || a.size() < 2 || a.compare(0, 2, "--") != 0) {
      args.positional_.push_back(a);
      continue;
    }
    if (a == "--") {
      only_positional = true;
      continue;
    }
    std::string name = a.substr(2);
    std::optional<std::string> value;
    if (const size_t eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name.resize(eq);
    }
    if (name == "help") {
      args.help_ = true;
      continue;
    }
    const FlagSpec* flag = FindFlag(spec, name);
    if (flag == nullptr) {
      return absl::InvalidArgumentError(
          absl::StrCat("unknown flag --", name, " for '", spec.name, "' (see ", spec.Command(), " --help)"));
    }
    if (flag->value_name.empty()) {
      if (value) return absl::InvalidArgumentError(absl::StrCat("--", name, " takes no value"));
      value = "true";
    } else if (!value) {
      if (i + 1 >= argv.size()) {
        return absl::InvalidArgumentError(absl::StrCat("--", name, " needs a value (", flag->value_name, ")"));
      }
      value = argv[++i];
    }
    args.values_[name].push_back(*value);
  }
  return args;
}

std::optional<std::string> Args::Get(const std::string& name) const {
  auto it = values_.find(name);
  if (it == values_.end()) return std::nullopt;
  return it->second.back();
}

const std::vector<std::string>& Args::GetAll(const std::string& name) const {
  static const std::vector<std::string> kNone;
  auto it = values_.find(name);
  return it == values_.end() ? kNone : it->second;
}

std::optional<Args> ParseOrExit(const VerbSpec& spec, const std::vector<std::string>& argv, int* exit_code,
                                bool allow_positional) {
  absl::StatusOr<Args> args = Args::Parse(spec, argv);
  std::string error;
  if (!args.ok()) {
    error = std::string(args.status().message());
  } else if (args->help()) {
    std::fputs(HelpText(spec).c_str(), stdout);
    *exit_code = 0;
    return std::nullopt;
  } else if (!allow_positional && !args->positional().empty()) {
    error = absl::StrCat("unexpected argument '", args->positional()[0], "'");
  }
  if (!error.empty()) {
    std::fprintf(stderr, "%s: %s\n", spec.Command().c_str(), error.c_str());
    *exit_code = 2;
    return std::nullopt;
  }
  return *std::move(args);
}

std::string HelpText(const VerbSpec& spec) {
  std::string out = absl::StrCat("usage: ", spec.Command(), " ", spec.usage, "\n\n", spec.summary, "\n");
  if (!spec.flags.empty()) absl::StrAppend(&out, "\nflags:\n");
  for (const FlagSpec& f : spec.flags) {
    std::string left = absl::StrCat("  --", f.name, f.value_name.empty() ? "" : " " + f.value_name);
    if (left.size() < 26) left.resize(26, ' ');
    absl::StrAppend(&out, left, " ", f.help, "\n");
  }
  absl::StrAppend(&out, "  --help                   this text\n");
  return out;
}

int Failure::operator()(absl::string_view message, int code) const {
  const std::string line = absl::StrCat(program, ": ", message, "\n");
  std::fwrite(line.data(), 1, line.size(), stderr);
  return code;
}

}  // namespace motionsearch::flags
