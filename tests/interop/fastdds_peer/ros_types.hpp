// ROS 2 message types for the Fast DDS peer, written by hand for this project (no ROS install, no
// fastddsgen): each struct mirrors its ROS 2 .msg/.srv definition field by field and (de)serializes
// itself as plain CDR (XCDR1, final extensibility), which is what rmw_fastrtps_cpp puts on the wire.
// `RosType<T>` adapts any of them to Fast DDS's TopicDataType under its ROS 2 DDS type name
// (`<pkg>::msg::dds_::<Type>_`, `<pkg>::srv::dds_::<Srv>_Request_` / `_Response_`).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <fastcdr/exceptions/Exception.h>
#include <fastdds/dds/topic/TopicDataType.hpp>

namespace ros {

using eprosima::fastcdr::Cdr;

// Upper bound of the CDR size of a string (length, characters, NUL, worst alignment).
inline size_t str_bound(const std::string& s) { return 4 + s.size() + 1 + 3; }

struct Time {  // builtin_interfaces/Time
  int32_t sec = 0;
  uint32_t nanosec = 0;
  void ser(Cdr& c) const { c << sec << nanosec; }
  void de(Cdr& c) { c >> sec >> nanosec; }
  static size_t bound() { return 8 + 3; }
};

struct Header {  // std_msgs/Header
  Time stamp;
  std::string frame_id;
  void ser(Cdr& c) const { stamp.ser(c); c << frame_id; }
  void de(Cdr& c) { stamp.de(c); c >> frame_id; }
  size_t bound() const { return Time::bound() + str_bound(frame_id); }
};

struct Vector3 {  // geometry_msgs/Vector3 (also Point: same layout)
  double x = 0, y = 0, z = 0;
  void ser(Cdr& c) const { c << x << y << z; }
  void de(Cdr& c) { c >> x >> y >> z; }
  static size_t bound() { return 24 + 7; }
};

struct Quaternion {  // geometry_msgs/Quaternion
  double x = 0, y = 0, z = 0, w = 1;
  void ser(Cdr& c) const { c << x << y << z << w; }
  void de(Cdr& c) { c >> x >> y >> z >> w; }
  static size_t bound() { return 32 + 7; }
};

struct Twist {  // geometry_msgs/Twist
  Vector3 linear, angular;
  void ser(Cdr& c) const { linear.ser(c); angular.ser(c); }
  void de(Cdr& c) { linear.de(c); angular.de(c); }
  size_t bound() const { return 2 * Vector3::bound(); }
};

inline void ser_array(Cdr& c, const double* a, size_t n) { c.serializeArray(a, n); }
inline void de_array(Cdr& c, double* a, size_t n) { c.deserializeArray(a, n); }

struct Odometry {  // nav_msgs/Odometry
  Header header;
  std::string child_frame_id;
  Vector3 position;  // pose.pose.position (geometry_msgs/Point)
  Quaternion orientation;
  std::array<double, 36> pose_covariance{};
  Twist twist;
  std::array<double, 36> twist_covariance{};
  void ser(Cdr& c) const {
    header.ser(c);
    c << child_frame_id;
    position.ser(c);
    orientation.ser(c);
    ser_array(c, pose_covariance.data(), 36);
    twist.ser(c);
    ser_array(c, twist_covariance.data(), 36);
  }
  void de(Cdr& c) {
    header.de(c);
    c >> child_frame_id;
    position.de(c);
    orientation.de(c);
    de_array(c, pose_covariance.data(), 36);
    twist.de(c);
    de_array(c, twist_covariance.data(), 36);
  }
  size_t bound() const {
    return header.bound() + str_bound(child_frame_id) + Vector3::bound() + Quaternion::bound() +
           2 * 36 * 8 + twist.bound() + 16;
  }
};

struct TransformStamped {  // geometry_msgs/TransformStamped
  Header header;
  std::string child_frame_id;
  Vector3 translation;
  Quaternion rotation;
  void ser(Cdr& c) const {
    header.ser(c);
    c << child_frame_id;
    translation.ser(c);
    rotation.ser(c);
  }
  void de(Cdr& c) {
    header.de(c);
    c >> child_frame_id;
    translation.de(c);
    rotation.de(c);
  }
  size_t bound() const {
    return header.bound() + str_bound(child_frame_id) + Vector3::bound() + Quaternion::bound();
  }
};

struct TFMessage {  // tf2_msgs/TFMessage
  std::vector<TransformStamped> transforms;
  void ser(Cdr& c) const {
    c << static_cast<uint32_t>(transforms.size());
    for (const auto& t : transforms) t.ser(c);
  }
  void de(Cdr& c) {
    uint32_t n = 0;
    c >> n;
    transforms.resize(n);
    for (auto& t : transforms) t.de(c);
  }
  size_t bound() const {
    size_t b = 4;
    for (const auto& t : transforms) b += t.bound();
    return b;
  }
};

struct RegionOfInterest {  // sensor_msgs/RegionOfInterest
  uint32_t x_offset = 0, y_offset = 0, height = 0, width = 0;
  bool do_rectify = false;
  void ser(Cdr& c) const { c << x_offset << y_offset << height << width << do_rectify; }
  void de(Cdr& c) { c >> x_offset >> y_offset >> height >> width >> do_rectify; }
  static size_t bound() { return 17 + 3; }
};

struct CameraInfo {  // sensor_msgs/CameraInfo
  Header header;
  uint32_t height = 0, width = 0;
  std::string distortion_model;
  std::vector<double> d;
  std::array<double, 9> k{}, r{};
  std::array<double, 12> p{};
  uint32_t binning_x = 0, binning_y = 0;
  RegionOfInterest roi;
  void ser(Cdr& c) const {
    header.ser(c);
    c << height << width << distortion_model;
    c << static_cast<uint32_t>(d.size());
    if (!d.empty()) ser_array(c, d.data(), d.size());
    ser_array(c, k.data(), 9);
    ser_array(c, r.data(), 9);
    ser_array(c, p.data(), 12);
    c << binning_x << binning_y;
    roi.ser(c);
  }
  void de(Cdr& c) {
    header.de(c);
    c >> height >> width >> distortion_model;
    uint32_t n = 0;
    c >> n;
    d.resize(n);
    if (n) de_array(c, d.data(), n);
    de_array(c, k.data(), 9);
    de_array(c, r.data(), 9);
    de_array(c, p.data(), 12);
    c >> binning_x >> binning_y;
    roi.de(c);
  }
  size_t bound() const {
    return header.bound() + 8 + str_bound(distortion_model) + 4 + 7 + 8 * d.size() +
           8 * 30 + 8 + RegionOfInterest::bound() + 8;
  }
};

struct Image {  // sensor_msgs/Image
  Header header;
  uint32_t height = 0, width = 0;
  std::string encoding;
  uint8_t is_bigendian = 0;
  uint32_t step = 0;
  std::vector<uint8_t> data;
  void ser(Cdr& c) const {
    header.ser(c);
    c << height << width << encoding << is_bigendian << step;
    c << static_cast<uint32_t>(data.size());
    if (!data.empty()) c.serializeArray(data.data(), data.size());
  }
  void de(Cdr& c) {
    header.de(c);
    c >> height >> width >> encoding >> is_bigendian >> step;
    uint32_t n = 0;
    c >> n;
    data.resize(n);
    if (n) c.deserializeArray(data.data(), n);
  }
  size_t bound() const {
    return header.bound() + 8 + str_bound(encoding) + 1 + 3 + 4 + 4 + data.size() + 8;
  }
};

struct TriggerRequest {  // std_srvs/Trigger request (an empty struct gets this placeholder)
  uint8_t structure_needs_at_least_one_member = 0;
  void ser(Cdr& c) const { c << structure_needs_at_least_one_member; }
  void de(Cdr& c) { c >> structure_needs_at_least_one_member; }
  static size_t bound() { return 1 + 3; }
};

struct TriggerResponse {  // std_srvs/Trigger response
  bool success = false;
  std::string message;
  void ser(Cdr& c) const { c << success << message; }
  void de(Cdr& c) { c >> success >> message; }
  size_t bound() const { return 1 + 3 + str_bound(message); }
};

// Adapts a message struct to Fast DDS. `max_size` sizes the writer's payload pool (the actual
// size per sample comes from `bound()`, an upper bound, through getSerializedSizeProvider).
template <typename T>
class RosType : public eprosima::fastdds::dds::TopicDataType {
 public:
  RosType(const std::string& dds_name, uint32_t max_size) {
    setName(dds_name.c_str());
    m_typeSize = max_size + 4;  // + encapsulation header
    m_isGetKeyDefined = false;
  }

  bool serialize(void* data, eprosima::fastrtps::rtps::SerializedPayload_t* payload) override {
    const T* msg = static_cast<const T*>(data);
    eprosima::fastcdr::FastBuffer buf(reinterpret_cast<char*>(payload->data), payload->max_size);
    Cdr ser(buf, Cdr::DEFAULT_ENDIAN, Cdr::DDS_CDR);
    payload->encapsulation = ser.endianness() == Cdr::BIG_ENDIANNESS ? CDR_BE : CDR_LE;
    try {
      ser.serialize_encapsulation();
      msg->ser(ser);
    } catch (eprosima::fastcdr::exception::Exception&) {
      return false;
    }
    payload->length = static_cast<uint32_t>(ser.getSerializedDataLength());
    return true;
  }

  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) override {
    T* msg = static_cast<T*>(data);
    eprosima::fastcdr::FastBuffer buf(reinterpret_cast<char*>(payload->data), payload->length);
    Cdr de(buf, Cdr::DEFAULT_ENDIAN, Cdr::DDS_CDR);
    try {
      de.read_encapsulation();
      payload->encapsulation = de.endianness() == Cdr::BIG_ENDIANNESS ? CDR_BE : CDR_LE;
      msg->de(de);
    } catch (eprosima::fastcdr::exception::Exception&) {
      return false;
    }
    return true;
  }

  std::function<uint32_t()> getSerializedSizeProvider(void* data) override {
    return [data]() { return static_cast<uint32_t>(4 + static_cast<const T*>(data)->bound()); };
  }

  void* createData() override { return new T(); }
  void deleteData(void* data) override { delete static_cast<T*>(data); }
  bool getKey(void*, eprosima::fastrtps::rtps::InstanceHandle_t*, bool) override { return false; }
};

}  // namespace ros
