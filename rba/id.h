// Strong ids: KeyframeId, LandmarkId and CameraId are distinct types that do not convert into
// each other, so that passing one where another is expected (AddMeasurement(keyframe, landmark))
// does not compile. Each holds a uint32_t and converts to and from it implicitly, so that loops,
// indexing, arithmetic and comparisons read as with plain integers: an implicit conversion takes
// at most one user-defined step, and LandmarkId -> uint32_t -> KeyframeId would take two.
#ifndef RBA_ID_H_
#define RBA_ID_H_

#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <type_traits>

namespace rba {

// An index of the kind named by Tag (an empty, never defined struct).
template <typename Tag>
class Id {
 public:
  constexpr Id() = default;
  constexpr Id(uint32_t value) : value_(value) {}         // NOLINT(google-explicit-constructor)
  constexpr operator uint32_t() const { return value_; }  // NOLINT(google-explicit-constructor)
  constexpr uint32_t value() const { return value_; }

  constexpr Id& operator++() {
    ++value_;
    return *this;
  }
  constexpr Id operator++(int) {
    const Id old = *this;
    ++value_;
    return old;
  }
  constexpr Id& operator--() {
    --value_;
    return *this;
  }
  constexpr Id operator--(int) {
    const Id old = *this;
    --value_;
    return old;
  }
  constexpr Id& operator+=(uint32_t n) {
    value_ += n;
    return *this;
  }

 private:
  uint32_t value_ = 0;
};

// Comparing ids of two kinds is a mistake as much as passing one for the other.
template <typename A, typename B, typename = std::enable_if_t<!std::is_same_v<A, B>>>
bool operator==(Id<A>, Id<B>) = delete;
template <typename A, typename B, typename = std::enable_if_t<!std::is_same_v<A, B>>>
bool operator!=(Id<A>, Id<B>) = delete;

struct KeyframeTag;
struct LandmarkTag;
struct CameraTag;
using KeyframeId = Id<KeyframeTag>;
using LandmarkId = Id<LandmarkTag>;
using CameraId = Id<CameraTag>;

inline constexpr KeyframeId kInvalidKeyframe = std::numeric_limits<uint32_t>::max();
inline constexpr LandmarkId kInvalidLandmark = std::numeric_limits<uint32_t>::max();
inline constexpr CameraId kInvalidCamera = std::numeric_limits<uint32_t>::max();

static_assert(sizeof(KeyframeId) == sizeof(uint32_t) && std::is_trivially_copyable_v<KeyframeId>,
              "an id is stored and copied as its uint32_t");
static_assert(!std::is_convertible_v<LandmarkId, KeyframeId> &&
                  !std::is_convertible_v<KeyframeId, LandmarkId>,
              "ids of two kinds must not convert into each other");

}  // namespace rba

namespace std {
template <typename Tag>
struct hash<rba::Id<Tag>> {
  size_t operator()(rba::Id<Tag> id) const noexcept { return hash<uint32_t>()(id.value()); }
};
// As uint32_t's, so that numeric_limits<KeyframeId>::max() is not the unspecialised 0.
template <typename Tag>
class numeric_limits<rba::Id<Tag>> : public numeric_limits<uint32_t> {};
}  // namespace std

#endif  // RBA_ID_H_
