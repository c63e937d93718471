// The DBN through the C API as a C++ caller uses it: RAII handles, training on synthetic
// data with latent classes and a progress/epoch callback, features that tell the
// classes apart, save/load, one network shared by several threads, and error paths.
#include <cstdio>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "ldf_test.hpp"

using namespace ldft;

namespace {

struct DbnDeleter {
  void operator()(LdfDbn* d) const { ldf_dbn_free(d); }
};
using DbnPtr = std::unique_ptr<LdfDbn, DbnDeleter>;

// `classes` binary prototypes over `dim` columns; each row a noisy copy of one.
void make_classes(size_t classes, size_t per_class, size_t dim, std::vector<float>& x,
                  std::vector<int>& label) {
  std::mt19937 rng(7);
  std::bernoulli_distribution on(0.3), keep(0.9);
  std::vector<std::vector<int>> proto(classes, std::vector<int>(dim));
  for (auto& p : proto)
    for (auto& v : p) v = on(rng);
  for (size_t r = 0; r < classes * per_class; ++r) {
    const size_t c = r % classes;
    for (size_t i = 0; i < dim; ++i) x.push_back(keep(rng) ? float(proto[c][i]) : float(1 - proto[c][i]));
    label.push_back(int(c));
  }
}

double one_nn_accuracy(const std::vector<float>& f, size_t d, const std::vector<int>& label) {
  const size_t n = label.size();
  size_t right = 0;
  for (size_t i = 0; i < n; ++i) {
    double best = 1e300;
    size_t arg = i;
    for (size_t j = 0; j < n; ++j) {
      if (j == i) continue;
      double s = 0;
      for (size_t k = 0; k < d; ++k) s += double(f[i * d + k] - f[j * d + k]) * (f[i * d + k] - f[j * d + k]);
      if (s < best) best = s, arg = j;
    }
    right += label[arg] == label[i];
  }
  return double(right) / double(n);
}

struct Seen {
  int epochs = 0;
  int progress = 0;
  double last_fraction = -1;
  bool monotone = true;
};

}  // namespace

int main() {
  std::printf("DBN (libldf %s)\n", ldf_version_string());
  const size_t classes = 4, per_class = 50, dim = 64;
  std::vector<float> x;
  std::vector<int> label;
  make_classes(classes, per_class, dim, x, label);
  const size_t n = label.size();

  LdfDbnParams p;
  CHECK_OK(ldf_dbn_params_default(&p));
  p.n_layers = 2;
  p.layer_sizes[0] = 48;
  p.layer_sizes[1] = 16;
  p.epochs = 20;
  p.batch_size = 20;
  Seen seen;
  p.progress = [](double f, void* user) -> int32_t {
    auto* s = static_cast<Seen*>(user);
    ++s->progress;
    s->monotone = s->monotone && f >= s->last_fraction;
    s->last_fraction = f;
    return 0;
  };
  p.progress_user_data = &seen;
  p.on_epoch = [](const LdfDbnEpochReport* r, void* user) -> int32_t {
    auto* s = static_cast<Seen*>(user);
    ++s->epochs;
    std::printf("    layer %zu epoch %zu/%zu: train %.5f held-out %.5f\n", r->layer, r->epoch, r->epochs,
                r->train_error, r->holdout_error);
    return 0;
  };
  p.on_epoch_user_data = &seen;
  LdfDbn* raw = nullptr;
  CHECK_OK(ldf_dbn_train(x.data(), n, dim, &p, &raw));
  DbnPtr dbn(raw);
  CHECK(seen.epochs >= 2 && seen.epochs <= 40, "epoch reports: " + std::to_string(seen.epochs));
  CHECK(seen.progress > 0 && seen.monotone && seen.last_fraction == 1.0, "progress reports, monotone, ending at 1");
  CHECK(ldf_dbn_input_dim(dbn.get()) == dim && ldf_dbn_output_dim(dbn.get()) == 16, "dimensions");

  std::vector<float> f(n * 16);
  CHECK_OK(ldf_dbn_forward(dbn.get(), x.data(), n, dim, f.data()));
  const double acc = one_nn_accuracy(f, 16, label);
  CHECK(acc >= 0.9, "1-NN accuracy of the 16-d features " + num(acc) + " (chance 0.25)");

  // Shared by threads: each gets the same bits.
  std::vector<std::vector<float>> outs(3, std::vector<float>(n * 16));
  std::vector<LdfStatus> st(3, -1);
  {
    std::vector<std::thread> ts;
    for (size_t t = 0; t < 3; ++t)
      ts.emplace_back([&, t] { st[t] = ldf_dbn_forward(dbn.get(), x.data(), n, dim, outs[t].data()); });
    for (auto& t : ts) t.join();
  }
  for (size_t t = 0; t < 3; ++t) CHECK(st[t] == LDF_OK && outs[t] == f, "thread " + std::to_string(t) + " same features");

  // Save and load.
  const std::string path = "ldf_test_dbn.ldfdbn";
  CHECK_OK(ldf_dbn_save(dbn.get(), path.c_str()));
  LdfDbn* back_raw = nullptr;
  CHECK_OK(ldf_dbn_load(path.c_str(), &back_raw));
  DbnPtr back(back_raw);
  std::vector<float> g(n * 16);
  CHECK_OK(ldf_dbn_forward(back.get(), x.data(), n, dim, g.data()));
  CHECK(g == f, "a loaded network gives the same features");

  // Errors.
  LdfDbn* untouched = nullptr;
  CHECK(ldf_dbn_train(x.data(), n, 0, &p, &untouched) == LDF_ERR_INVALID_ARG && !last_error().empty(),
        "zero columns refused");
  std::vector<float> bad = x;
  bad[3] = 2.0f;
  CHECK(ldf_dbn_train(bad.data(), n, dim, &p, &untouched) == LDF_ERR_INVALID_ARG, "value 2 refused (Bernoulli)");
  CHECK(ldf_dbn_forward(dbn.get(), x.data(), n / 2, dim / 2, g.data()) == LDF_ERR_INVALID_ARG,
        "wrong column count refused");
  CHECK(ldf_dbn_load("no-such-file.ldfdbn", &untouched) == LDF_ERR_IO, "missing file");
  p.on_epoch = [](const LdfDbnEpochReport*, void*) -> int32_t { return 1; };
  CHECK(ldf_dbn_train(x.data(), n, dim, &p, &untouched) == LDF_ERR_CANCELLED, "cancel from the epoch callback");
  CHECK(untouched == nullptr, "*out untouched by failed calls");
  std::remove(path.c_str());
  return summary("dbn");
}
