#include "render/dvr.h"

namespace vmdsm::render {

DvrTable::DvrTable(std::shared_ptr<const TransferFunction> tf, double lo, double hi, double step,
                   double unitDistance, double earlyTermination)
    : tf_(std::move(tf)),
      lo_(lo),
      hi_(hi),
      invWidth_(1.0 / (hi - lo)),
      step_(step),
      stepOverUnit_(step / unitDistance),
      earlyTermination_(earlyTermination),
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
}

}  // namespace vmdsm::render
