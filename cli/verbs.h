// The verbs of the `motionsearch` command. Each takes the arguments after the
// verb and returns the process exit code: 0 success, 1 failure, 2 bad usage.
#ifndef MOTIONSEARCH_CLI_VERBS_H_
#define MOTIONSEARCH_CLI_VERBS_H_

#include <string>
#include <vector>

namespace motionsearch::cli {

int RunInspect(const std::vector<std::string>& argv);
int RunIndex(const std::vector<std::string>& argv);
int RunQuery(const std::vector<std::string>& argv);
int RunEval(const std::vector<std::string>& argv);
int RunStatus(const std::vector<std::string>& argv);
int RunHealth(const std::vector<std::string>& argv);
int RunTune(const std::vector<std::string>& argv);
int RunExport(const std::vector<std::string>& argv);
int RunAdd(const std::vector<std::string>& argv);
int RunRemove(const std::vector<std::string>& argv);
int RunReindex(const std::vector<std::string>& argv);
int RunList(const std::vector<std::string>& argv);
int RunInfo(const std::vector<std::string>& argv);

}  // namespace motionsearch::cli

#endif  // MOTIONSEARCH_CLI_VERBS_H_
