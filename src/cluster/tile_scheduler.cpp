#include "cluster/tile_scheduler.h"

#include <algorithm>

namespace vmdsm::cluster {

std::string_view scheduleName(Schedule s) {
    switch (s) {
        case Schedule::kStatic: return "static";
        case Schedule::kAffinity: return "affinity";
        default: return "dynamic";
    }
}

Result<Schedule> parseSchedule(std::string_view s) {
    if (s == "dynamic") return Schedule::kDynamic;
    if (s == "static") return Schedule::kStatic;
    if (s == "affinity") return Schedule::kAffinity;
    return fail("--schedule: unknown schedule '", std::string(s),
                "' (known: dynamic, static, affinity)");
}

uint32_t numTasks(uint32_t numTiles, uint32_t tilesPerTask) {
    return tilesPerTask == 0 ? 0 : (numTiles + tilesPerTask - 1) / tilesPerTask;
}

TaskRange taskRange(uint32_t task, uint32_t tilesPerTask, uint32_t numTiles) {
    TaskRange r;
    r.task = task;
    r.firstTile = task * tilesPerTask;
    r.numTiles = r.firstTile >= numTiles ? 0 : std::min(tilesPerTask, numTiles - r.firstTile);
    return r;
}

std::vector<uint32_t> staticTasks(uint32_t tasks, uint32_t index, uint32_t workers) {
    std::vector<uint32_t> out;
    if (workers == 0) return out;
    for (uint32_t t = index; t < tasks; t += workers) out.push_back(t);
    return out;
}

TileScheduler::TileScheduler(Schedule schedule, uint32_t numTiles, uint32_t tilesPerTask,
                             unsigned backlog, std::vector<int> workers)
    : schedule_(schedule),
      numTiles_(numTiles),
      tilesPerTask_(std::max<uint32_t>(1, tilesPerTask)),
      numTasks_(cluster::numTasks(numTiles, std::max<uint32_t>(1, tilesPerTask))),
      backlog_(std::max(1u, backlog)),
      workers_(std::move(workers)) {
    std::sort(workers_.begin(), workers_.end());
    outstanding_.assign(workers_.size(), 0);
    holder_.assign(numTasks_, -1);
    doneFlag_.assign(numTasks_, 0);
    doneBy_.assign(numTasks_, -1);
    home_.assign(workers_.size(), {});
}

int TileScheduler::indexOf(int worker) const {
    auto it = std::lower_bound(workers_.begin(), workers_.end(), worker);
    return it != workers_.end() && *it == worker ? int(it - workers_.begin()) : -1;
}

unsigned TileScheduler::outstanding(int worker) const {
    const int i = indexOf(worker);
    return i < 0 ? 0 : outstanding_[size_t(i)];
}

std::vector<Assignment> TileScheduler::startFrame() {
    std::fill(outstanding_.begin(), outstanding_.end(), 0u);
    std::fill(holder_.begin(), holder_.end(), -1);
    std::fill(doneFlag_.begin(), doneFlag_.end(), uint8_t(0));
    std::fill(doneBy_.begin(), doneBy_.end(), -1);
    pool_.clear();
    home_.assign(workers_.size(), {});
    done_ = 0;
    if (workers_.empty()) {
        for (uint32_t t = 0; t < numTasks_; ++t) pool_.push_back(t);
        return {};
    }
    if (schedule_ == Schedule::kStatic) {
        const uint32_t w = uint32_t(workers_.size());
        for (uint32_t t = 0; t < numTasks_; ++t) {
            holder_[t] = workers_[t % w];
            ++outstanding_[t % w];
        }
        return {};
    }
    if (schedule_ == Schedule::kAffinity) {
        bool known = prefer_.size() == numTasks_;
        for (size_t t = 0; known && t < prefer_.size(); ++t) known = indexOf(prefer_[t]) >= 0;
        const size_t w = workers_.size();
        for (uint32_t t = 0; t < numTasks_; ++t)
            home_[known ? size_t(indexOf(prefer_[t])) : size_t(uint64_t(t) * w / numTasks_)]
                .push_back(t);
        return next();
    }
    for (uint32_t t = 0; t < numTasks_; ++t) pool_.push_back(t);
    return next();
}

void TileScheduler::eraseUnassigned(uint32_t task) {
    if (auto it = std::find(pool_.begin(), pool_.end(), task); it != pool_.end()) {
        pool_.erase(it);
        return;
    }
    for (auto& h : home_)
        if (auto it = std::find(h.begin(), h.end(), task); it != h.end()) {
            h.erase(it);
            return;
        }
}

bool TileScheduler::takeFor(size_t i, uint32_t& task) {
    if (!pool_.empty()) {  // dynamic, static: every task; affinity: a lost worker's, in task order
        task = pool_.front();
        pool_.pop_front();
        return true;
    }
    if (!home_[i].empty()) {
        task = home_[i].front();
        home_[i].pop_front();
        return true;
    }
    // Steal from the far end of the longest list: the victim keeps the tasks next to the ones
    // it is rendering, the thief takes the ones it would reach last.
    size_t victim = home_.size();
    for (size_t j = 0; j < home_.size(); ++j)
        if (!home_[j].empty() && (victim == home_.size() || home_[j].size() > home_[victim].size()))
            victim = j;
    if (victim == home_.size()) return false;
    task = home_[victim].back();
    home_[victim].pop_back();
    return true;
}

bool TileScheduler::complete(int worker, uint32_t task) {
    if (task >= numTasks_ || doneFlag_[task]) return false;
    // A result from a worker the task was taken away from still counts: the pixels are the same.
    const int h = holder_[task];
    if (h >= 0) {
        const int i = indexOf(h);
        if (i >= 0 && outstanding_[size_t(i)] > 0) --outstanding_[size_t(i)];
    } else {
        // It was back in the pool (its holder was lost): remove it from there.
        eraseUnassigned(task);
    }
    holder_[task] = -1;
    doneBy_[task] = worker;
    doneFlag_[task] = 1;
    ++done_;
    return true;
}

std::vector<Assignment> TileScheduler::next() {
    std::vector<Assignment> out;
    // Round-robin over workers so that every backlog fills evenly. Static frames re-issue a lost
    // worker's tasks at once (there is no backlog to keep).
    const bool limited = schedule_ != Schedule::kStatic;
    bool progress = true;
    while (progress) {
        progress = false;
        for (size_t i = 0; i < workers_.size(); ++i) {
            uint32_t t = 0;
            if ((limited && outstanding_[i] >= backlog_) || !takeFor(i, t)) continue;
            holder_[t] = workers_[i];
            ++outstanding_[i];
            out.push_back({workers_[i], t});
            progress = true;
        }
    }
    return out;
}

size_t TileScheduler::workerLost(int worker) {
    const int i = indexOf(worker);
    if (i < 0) return 0;
    size_t taken = 0;
    for (uint32_t t = 0; t < numTasks_; ++t) {
        if (holder_[t] == worker && !doneFlag_[t]) {
            holder_[t] = -1;
            pool_.push_back(t);
            ++taken;
        }
    }
    reissued_ += taken;
    if (size_t(i) < home_.size()) {  // kAffinity: its home tasks not yet handed out
        for (uint32_t t : home_[size_t(i)]) pool_.push_back(t);
        home_.erase(home_.begin() + i);
    }
    workers_.erase(workers_.begin() + i);
    outstanding_.erase(outstanding_.begin() + i);
    // Keep the pool in task order, so re-issued tiles go out before later ones.
    std::sort(pool_.begin(), pool_.end());
    return taken;
}

}  // namespace vmdsm::cluster
