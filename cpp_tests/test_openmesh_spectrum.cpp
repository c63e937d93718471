// The spectrum and the signatures of OpenMesh-loaded files through the C API:
// sphere.off against the unit sphere's l(l+1) with complete clusters, M-orthonormality
// and the heat-trace identity recomputed here, SI-HKS equal whether the arrays come
// from OpenMesh or libldf's own reader, a progress callback, and two_pieces.off's
// left-out component as NaN rows.
#include "openmesh_util.hpp"

using namespace ldft;

namespace {

struct Log {
  int calls = 0;
  double last = 0.0;
  bool monotone = true;
};

int32_t on_progress(double fraction, void* user) {
  Log& log = *static_cast<Log*>(user);
  log.monotone = log.monotone && fraction >= log.last && fraction <= 1.0;
  log.last = fraction;
  ++log.calls;
  return 0;
}

void sphere() {
  std::printf("sphere.off\n");
  OMesh om;
  if (!CHECK(load(om, data_path("sphere.off")), "OpenMesh reads sphere.off")) return;
  const Arrays a = arrays_from(om);
  MeshPtr m = make_mesh(a);
  if (!m) return;
  const size_t n = a.nv(), k = 36;  // bands l = 0..5: 1 + 3 + 5 + 7 + 9 + 11
  LdfSpectrumParams sp;
  CHECK_OK(ldf_spectrum_params_default(&sp));
  Log log;
  sp.k = k;
  sp.progress = on_progress;
  sp.progress_user_data = &log;
  std::vector<double> lambda(k), phi(n * k), mass(n);
  CHECK_OK(ldf_mesh_spectrum_with_params(m.get(), &sp, lambda.data(), phi.data()));
  CHECK(log.calls >= 2 && log.monotone && log.last == 1.0,
        "progress reported " + std::to_string(log.calls) + " times, monotone, ending at 1");

  std::vector<int> per_band(6, 0);
  double worst = 0.0;
  for (size_t i = 0; i < k; ++i) {
    const int l = static_cast<int>(std::lround((-1.0 + std::sqrt(1.0 + 4.0 * lambda[i])) / 2.0));
    if (l >= 0 && l < 6) ++per_band[l];
    if (i > 0) worst = std::max(worst, std::fabs(lambda[i] - l * (l + 1.0)) / (l * (l + 1.0)));
  }
  CHECK(std::fabs(lambda[0]) < 1e-10, "lambda_0 = 0");
  CHECK(per_band == std::vector<int>({1, 3, 5, 7, 9, 11}), "every cluster complete (2l+1 members)");
  // 642 vertices: the O(h^2) discretization error grows like l^2, 4.7% at l = 5.
  CHECK(worst < 0.06, "eigenvalues within 6% of l(l+1): worst " + num(worst));

  CHECK_OK(ldf_mesh_mass(m.get(), mass.data(), n));
  double ortho = 0.0;
  for (size_t p = 0; p < k; ++p)
    for (size_t q = 0; q <= p; ++q) {
      double dot = 0.0;
      for (size_t i = 0; i < n; ++i) dot += phi[i * k + p] * mass[i] * phi[i * k + q];
      ortho = std::max(ortho, std::fabs(dot - (p == q ? 1.0 : 0.0)));
    }
  CHECK(ortho < 1e-8, "eigenvectors M-orthonormal: worst " + num(ortho));

  // Heat trace: sum_i M_i h(i, t) = sum_j exp(-lambda_j t).
  const std::vector<double> times = {0.01, 0.1, 1.0};
  std::vector<double> h(n * times.size());
  sp.progress = nullptr;
  CHECK_OK(ldf_mesh_hks(m.get(), times.data(), times.size(), &sp, h.data()));
  for (size_t j = 0; j < times.size(); ++j) {
    double lhs = 0.0, rhs = 0.0;
    for (size_t i = 0; i < n; ++i) lhs += mass[i] * h[i * times.size() + j];
    for (size_t i = 0; i < k; ++i) rhs += std::exp(-lambda[i] * times[j]);
    CHECK_CLOSE(lhs, rhs, 1e-9, "heat trace at t = " + num(times[j]));
  }

  // SI-HKS: the same numbers from OpenMesh's arrays and from ldf_mesh_read.
  LdfSihksParams sh;
  CHECK_OK(ldf_sihks_params_default(&sh));
  sh.spectrum.k = k;
  std::vector<double> s1(n * sh.frequencies), s2(n * sh.frequencies);
  CHECK_OK(ldf_mesh_sihks(m.get(), &sh, s1.data()));
  LdfMesh* raw = nullptr;
  CHECK_OK(ldf_mesh_read(data_path("sphere.off").c_str(), &raw));
  MeshPtr read(raw);
  if (read) CHECK_OK(ldf_mesh_sihks(read.get(), &sh, s2.data()));
  double diff = 0.0, top = 0.0;
  for (size_t i = 0; i < s1.size(); ++i) {
    diff = std::max(diff, std::fabs(s1[i] - s2[i]));
    top = std::max(top, std::fabs(s1[i]));
  }
  CHECK(std::isfinite(top) && top > 0.0 && diff <= 1e-6 * top,
        "SI-HKS from OpenMesh's arrays == from ldf_mesh_read: " + num(diff) + " of " + num(top));
}

void two_pieces() {
  std::printf("two_pieces.off\n");
  OMesh om;
  if (!CHECK(load(om, data_path("two_pieces.off")), "OpenMesh reads two_pieces.off")) return;
  const Arrays a = arrays_from(om);
  const Reference ref = reference(a);
  MeshPtr m = make_mesh(a);
  if (!m) return;
  const size_t n = a.nv();
  std::vector<double> s(n * 6);
  CHECK_OK(ldf_mesh_sihks(m.get(), nullptr, s.data()));
  size_t nan_rows = 0, finite_rows = 0;
  for (size_t i = 0; i < n; ++i) {
    bool all_nan = true, all_finite = true;
    for (size_t c = 0; c < 6; ++c) {
      all_nan = all_nan && std::isnan(s[i * 6 + c]);
      all_finite = all_finite && std::isfinite(s[i * 6 + c]);
    }
    nan_rows += all_nan;
    finite_rows += all_finite;
  }
  CHECK(nan_rows + finite_rows == n, "every row either all NaN or all finite");
  CHECK(finite_rows == ref.kept_vertices,
        "finite rows = the largest component's " + std::to_string(ref.kept_vertices) + " vertices");
}

}  // namespace

int main(int, char** argv) {
  sphere();
  two_pieces();
  return summary(argv[0]);
}
