// debunch: bus bunching control — simulate, evaluate, train, reproduce (model.md §6).
#include <algorithm>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "commands.hpp"
#include "debunch/common/error.hpp"
#include "debunch/common/parallel.hpp"
#include "debunch_version.hpp"  // generated: DEBUNCH_VERSION, DEBUNCH_GIT_COMMIT

namespace {

// Levenshtein distance, for "did you mean" on a mistyped subcommand.
size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

// The hint printed under a usage error: the closest subcommand to an unknown first word,
// else where to read the usage.
std::string usage_hint(const CLI::App& app, int argc, char** argv) {
  const CLI::App* sub = nullptr;
  for (const CLI::App* s : app.get_subcommands()) sub = s;
  if (sub != nullptr) return "run 'debunch " + sub->get_name() + " --help' for its options";
  const std::string first = argc > 1 ? argv[1] : "";
  if (!first.empty() && first[0] != '-') {
    std::string best;
    size_t best_distance = 0;
    for (const CLI::App* s : app.get_subcommands([](const CLI::App*) { return true; })) {
      const size_t d = edit_distance(first, s->get_name());
      if (best.empty() || d < best_distance) best = s->get_name(), best_distance = d;
    }
    std::string hint = "'" + first + "' is not a debunch command";
    if (!best.empty() && best_distance <= std::max<size_t>(2, first.size() / 2))
      hint += "; did you mean " + best + "?";
    return hint + " (run 'debunch --help' for the list)";
  }
  return "run 'debunch --help' for the commands";
}

}  // namespace

int main(int argc, char** argv) {
  const debunch::parallel::Session mpi(argc, argv);  // under mpirun: one of several ranks
  CLI::App app{
      "debunch: a looped, signalized bus corridor with holding, signal priority and cruise "
      "speed control, classic controllers and a DPPO-trained multi-strategy controller."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "debunch " DEBUNCH_VERSION " (commit " DEBUNCH_GIT_COMMIT ")");
  debunch::cli::register_simulate(app);
  debunch::cli::register_evaluate(app);
  debunch::cli::register_bound(app);
  debunch::cli::register_gtfs(app);
  debunch::cli::register_scenario(app);
  debunch::cli::register_sweep(app);
  debunch::cli::register_sumo(app);
  debunch::cli::register_benchmark(app);
#ifdef DEBUNCH_HAVE_SERVE
  debunch::cli::register_serve(app);
  debunch::cli::register_replay(app);
#endif
  register_train(app);
  register_reproduce(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // Every usage error exits 2, like a refused input (README "Exit codes").
    std::fprintf(stderr, "debunch: %s\n%s\n", e.what(), usage_hint(app, argc, argv).c_str());
    return 2;
  } catch (const debunch::RunFailed& e) {
    return debunch::parallel::fail(e.what(), 3);  // a run that broke the model's rules
  } catch (const debunch::Error& e) {
    return debunch::parallel::fail(e.what(), 2);  // with MPI: ends every rank
  } catch (const std::exception& e) {
    return debunch::parallel::fail(std::string("internal error: ") + e.what(), 3);
  }
  return 0;
}
