#include "render/dvr.h"

namespace vmdsm::render {

DvrTable::DvrTable(std::shared_ptr<const TransferFunction> tf, double lo, double hi, double step,
                   double unitDistance, double earlyTermination, bool preintegrated)
    : tf_(std::move(tf)),
      lo_(lo),
      hi_(hi),
      invWidth_(1.0 / (hi - lo)),
      step_(step),
      unit_(unitDistance),
      stepOverUnit_(step / unitDistance),
      earlyTermination_(earlyTermination),
      preintegrated_(preintegrated),
      prefix_(size_t(kBins) + 1, 0) {
    // The opacity curve's knots: its maximum over a bin is at the bin's ends or at a knot inside.
    std::vector<double> knots;
    if (!tf_->opacityCurve().empty())
        for (const auto& [x, a] : tf_->opacityCurve()) knots.push_back(x);
    else
        for (const TfPoint& p : tf_->points()) knots.push_back(p.x);
    size_t next = 0;
    for (int i = 0; i < kBins; ++i) {
        // A little beyond the bin on both sides: a value's bin is found by rounding, so a sample
        // may sit a rounding error outside the bin it is looked up in.
        const double a = (double(i) - 1e-3) / kBins, b = (double(i) + 1 + 1e-3) / kBins;
        bool marked = tf_->opacity(a) > 0 || tf_->opacity(b) > 0;
        while (next < knots.size() && knots[next] < a) ++next;
        for (size_t k = next; !marked && k < knots.size() && knots[k] <= b; ++k)
            marked = tf_->opacity(knots[k]) > 0;
        prefix_[size_t(i) + 1] = prefix_[size_t(i)] + (marked ? 1 : 0);
    }
    if (!preintegrated_) return;
    // T and E node by node, Simpson's rule on 8 sub-intervals of each (the opacity is piecewise
    // linear, its logarithm smooth between knots; 4096 nodes put the error far below 1e-6).
    tauInt_.assign(size_t(kIntegralNodes) + 1, 0.0);
    emitInt_.assign(size_t(kIntegralNodes) + 1, Vec3(0.0));
    constexpr int kSub = 8;
    const double hx = 1.0 / (double(kIntegralNodes) * kSub);
    for (int i = 0; i < kIntegralNodes; ++i) {
        double t = 0;
        Vec3 e(0.0);
        for (int j = 0; j <= kSub; ++j) {
            const double x = (double(i) * kSub + j) * hx;
            const double w = (j == 0 || j == kSub) ? 1.0 : (j % 2 ? 4.0 : 2.0);
            const double tx = tau(x);
            t += w * tx;
            e += tf_->color(x) * (w * tx);
        }
        tauInt_[size_t(i) + 1] = tauInt_[size_t(i)] + t * hx / 3.0;
        emitInt_[size_t(i) + 1] = emitInt_[size_t(i)] + e * (hx / 3.0);
    }
}

void DvrTable::integrals(double x, double& t, Vec3& e) const {
    if (x <= 0) {  // below the window: the value of its bottom
        const double t0 = tau(0.0);
        t = t0 * x;
        e = tf_->color(0.0) * (t0 * x);
        return;
    }
    const size_t n = size_t(kIntegralNodes);
    if (x >= 1) {
        const double t1 = tau(1.0);
        t = tauInt_[n] + t1 * (x - 1);
        e = emitInt_[n] + tf_->color(1.0) * (t1 * (x - 1));
        return;
    }
    const double fx = x * double(kIntegralNodes);
    const size_t i = std::min(n - 1, size_t(fx));
    const double w = fx - double(i);
    t = tauInt_[i] + (tauInt_[i + 1] - tauInt_[i]) * w;
    e = emitInt_[i] + (emitInt_[i + 1] - emitInt_[i]) * w;
}

}  // namespace vmdsm::render
