#pragma once
// FileLock: one process at a time on an output (a synthetic world's folder, a training run's
// state). An exclusive flock on a lock file, held for the object's life and released by the
// operating system when the process ends, even when it is killed. The file holds the holder's
// process id, so that a refused second process can say which process it waits for.
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <string_view>

#include "r4d/core/error.hpp"

namespace r4d::io {

class FileLock {
public:
    // What to do with the lock file when the lock ends: keep it (a marker others read, as the
    // synthetic world's), or remove it (nothing left behind by a finished run).
    enum class File { keep, remove };

    // Throws Error(path, "<busy>, process <pid>") when another process holds the lock.
    FileLock(const std::filesystem::path& path, std::string_view busy, File file = File::keep)
        : path_(path), file_(file) {
        // A holder that removes its file on release may do so between our open and our flock:
        // the lock then sits on a file no longer at `path`, so take it again on the new one.
        for (int attempt = 0;; ++attempt) {
            fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
            require(fd_ >= 0, path.string(), "cannot open the lock file");
            if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
                std::string holder(32, '\0');
                const ssize_t n = ::pread(fd_, holder.data(), holder.size(), 0);
                holder.resize(n > 0 ? static_cast<std::size_t>(n) : 0);
                while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
                ::close(fd_);
                throw Error(path.string(), std::string(busy) +
                                               (holder.empty() ? std::string(" (another process holds the lock)")
                                                               : ", process " + holder));
            }
            struct stat held {}, named {};
            if (::fstat(fd_, &held) == 0 && ::stat(path.c_str(), &named) == 0 && held.st_ino == named.st_ino &&
                held.st_dev == named.st_dev)
                break;
            ::close(fd_);
            require(attempt < 100, path.string(), "the lock file keeps being replaced");
        }
        // The process id serves a refused process's message only: the lock holds without it.
        const std::string pid = std::to_string(::getpid()) + "\n";
        [[maybe_unused]] const bool written =
            ::ftruncate(fd_, 0) == 0 && ::pwrite(fd_, pid.data(), pid.size(), 0) == static_cast<ssize_t>(pid.size());
    }
    ~FileLock() {
        if (file_ == File::remove) ::unlink(path_.c_str());  // while still held: see the constructor
        ::close(fd_);                                         // closing releases the lock
    }
    FileLock(const FileLock&) = delete;
    FileLock& operator=(const FileLock&) = delete;

private:
    std::filesystem::path path_;
    File file_;
    int fd_ = -1;
};

}  // namespace r4d::io
