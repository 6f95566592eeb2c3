// A stand-in for the public Spot ROS 2 driver (bdaiinstitute/spot_ros2, ROS 2 Humble, default RMW
// rmw_fastrtps_cpp) launched with `spot_name:=spot`, on eProsima Fast DDS 2.9 (Debian 12's
// libfastrtps-dev), for tests/fastdds_interop.rs. Written for this project; no ROS install needed.
//
// It speaks the ROS 2 DDS conventions as rmw_fastrtps does: topics `rt/<name>`, types
// `<pkg>::msg::dds_::<T>_`, services as `rq/<name>Request` + `rr/<name>Reply` with
// `std_srvs::srv::dds_::Trigger_Request_` / `Trigger_Response_`, plain CDR (XCDR1) payloads.
//
// Request/reply, the way rmw_fastrtps_cpp does it (rmw_fastrtps_shared_cpp, ServiceListener and
// __rmw_send_response; also Fast DDS's own ReplierImpl::fill_related_sample_identity): the payload
// carries no request header. A request is identified by its DDS sample identity (writer GUID +
// sequence number); if the request's inline QoS carries a related_sample_identity whose writer
// GUID is known (a ROS 2 rmw_fastrtps client puts its *reply reader's* GUID there, sequence number
// unknown), that GUID replaces the writer GUID. The reply is written with
// WriteParams::related_sample_identity = that identity, which Fast DDS sends as inline QoS
// PID_RELATED_SAMPLE_IDENTITY (0x0083) and PID_CUSTOM_RELATED_SAMPLE_IDENTITY (0x800f).
// => ros2-client must use ServiceMapping::Enhanced against this (and against rmw_fastrtps):
// Enhanced writes no payload header, identifies its request by the sample identity of the DATA
// it wrote, and matches replies by their related_sample_identity inline QoS, which RustDDS reads
// under both parameter ids. (Basic would prepend a 24-byte RequestHeader to the payload and
// Cyclone a 16-byte header, which this server would mis-decode as the request body.)
//
// Publishes (wall-clock stamps, like the driver):
//   /spot/odometry               nav_msgs/Odometry 50 Hz, spot/odom -> spot/body, a unicycle
//                                driven by /spot/cmd_vel (each Twist held 0.125 s, then stop)
//   /tf_static                   tf2_msgs/TFMessage once (reliable, transient_local, depth 1):
//                                spot/body -> spot/<cam>_fisheye for the five body cameras
//   /spot/camera/<cam>/camera_info  sensor_msgs/CameraInfo ~5 Hz (640x480 plumb_bob, D = 0)
//   /spot/camera/<cam>/image     sensor_msgs/Image ~5 Hz, 640x480 bgr8 (921,600 bytes: fragmented)
// Serves std_srvs/Trigger /spot/claim, /spot/power_on, /spot/stand, /spot/sit, /spot/release and
// ignores cmd_vel until claim, power_on and stand have succeeded in that order.
// Prints one JSON line per notable event on stdout and a summary line at the end.
//
// Network: only a UDPv4 transport restricted to 127.0.0.1 (no shared memory, no other interface).
//
// Usage: fastdds_peer DOMAIN_ID DURATION_S

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/rtps/common/WriteParams.h>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>

#include "ros_types.hpp"

using namespace eprosima::fastdds::dds;
using eprosima::fastrtps::rtps::GUID_t;
using eprosima::fastrtps::rtps::SampleIdentity;
using eprosima::fastrtps::rtps::WriteParams;

namespace {

// ---- Constants of the simulated robot --------------------------------------------------------

const char* kNs = "spot";            // spot_name:=spot
const double kCmdDurationS = 0.125;  // spot_ros2 cmd_duration: each Twist is held this long
const double kOdomRateHz = 50.0;
const int kCameraEveryNthTick = 10;  // 50 Hz / 10 = 5 Hz
const uint32_t kW = 640, kH = 480;
const double kFx = 330.0, kFy = 330.0, kCx = 320.0, kCy = 240.0;
// Pose covariance diagonal (x, y, z, roll, pitch, yaw), odom frame.
const double kPoseCovDiag[6] = {1e-4, 4e-4, 1e-6, 1e-6, 1e-6, 9e-4};

// Body cameras: position in spot/body (x fwd, y left, z up), the direction the optical axis looks
// (yaw about body z, then pitch down), and the roll about the optical axis relative to an upright
// camera (image x right, y down). Spot's body cameras are mounted rolled: the SDK rotates
// frontleft ~78 deg and frontright ~102 deg to make the images upright, and right by 180 deg.
struct CameraMount {
  const char* name;
  double x, y, z;
  double yaw_deg, pitch_down_deg, roll_deg;
};
const CameraMount kCameras[5] = {
    {"frontleft", 0.415, 0.037, 0.020, 15.0, 25.0, 78.0},
    {"frontright", 0.415, -0.037, 0.020, -15.0, 25.0, 102.0},
    {"left", -0.165, 0.110, 0.000, 90.0, 20.0, 0.0},
    {"right", -0.165, -0.110, 0.000, -90.0, 20.0, 180.0},
    {"back", -0.425, 0.000, 0.010, 180.0, 20.0, 0.0},
};

// ---- Output ----------------------------------------------------------------------------------

std::mutex g_out_mutex;
const auto g_start = std::chrono::steady_clock::now();
volatile std::sig_atomic_t g_stop = 0;

double since_start() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - g_start).count();
}

void emit(const std::string& json) {
  std::lock_guard<std::mutex> lock(g_out_mutex);
  std::fputs(json.c_str(), stdout);
  std::fputc('\n', stdout);
  std::fflush(stdout);
}

std::string num(double v) {
  std::ostringstream o;
  o.precision(12);
  o << v;
  return o.str();
}

void on_signal(int) { g_stop = 1; }

// ---- Small quaternion algebra ----------------------------------------------------------------

struct Q {
  double w, x, y, z;
};
Q mul(const Q& a, const Q& b) {
  return {a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z, a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
          a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x, a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w};
}
Q axis_angle(double ax, double ay, double az, double angle) {
  const double s = std::sin(angle / 2);
  return {std::cos(angle / 2), ax * s, ay * s, az * s};
}
double deg(double d) { return d * M_PI / 180.0; }

// spot/body -> optical frame of a camera mounted as `m`: yaw about body z, pitch down about the
// new y, then the fixed body->optical axis swap (optical z = forward, x = right, y = down), then
// the roll about the optical axis.
Q camera_rotation(const CameraMount& m) {
  const Q yaw = axis_angle(0, 0, 1, deg(m.yaw_deg));
  const Q pitch = axis_angle(0, 1, 0, deg(m.pitch_down_deg));
  const Q optical = {0.5, -0.5, 0.5, -0.5};  // columns: x_opt = -y_body, y_opt = -z_body, z_opt = x_body
  const Q roll = axis_angle(0, 0, 1, deg(m.roll_deg));
  return mul(mul(mul(yaw, pitch), optical), roll);
}

ros::Time wall_stamp() {
  const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                      std::chrono::system_clock::now().time_since_epoch())
                      .count();
  ros::Time t;
  t.sec = static_cast<int32_t>(ns / 1000000000);
  t.nanosec = static_cast<uint32_t>(ns % 1000000000);
  return t;
}

// ---- Listeners -------------------------------------------------------------------------------

// Prints the first match of an endpoint (discovery time since the peer's start).
class MatchListener : public DataWriterListener, public DataReaderListener {
 public:
  explicit MatchListener(std::string topic) : topic_(std::move(topic)) {}
  void on_publication_matched(DataWriter*, const PublicationMatchedStatus& s) override {
    matched_ = s.current_count;
    if (s.current_count_change > 0 && !first_.exchange(true)) {
      emit("{\"event\":\"first_subscriber_matched\",\"topic\":\"" + topic_ +
           "\",\"t_s\":" + num(since_start()) + "}");
    }
  }
  void on_subscription_matched(DataReader*, const SubscriptionMatchedStatus& s) override {
    matched_ = s.current_count;
    if (s.current_count_change > 0 && !first_.exchange(true)) {
      emit("{\"event\":\"first_publisher_matched\",\"topic\":\"" + topic_ +
           "\",\"t_s\":" + num(since_start()) + "}");
    }
  }
  int matched() const { return matched_.load(); }

 protected:
  std::string topic_;
  std::atomic<bool> first_{false};
  std::atomic<int> matched_{0};
};

// The robot's command state, shared by the cmd_vel listener and the main loop.
struct Robot {
  std::mutex m;
  bool claimed = false, powered = false, standing = false;
  ros::Twist cmd;
  std::chrono::steady_clock::time_point cmd_time{};
  bool have_cmd = false;
  uint64_t obeyed = 0, ignored = 0;
  bool ready() const { return claimed && powered && standing; }
};

class CmdVelListener : public MatchListener {
 public:
  CmdVelListener(std::string topic, Robot& robot) : MatchListener(std::move(topic)), robot_(robot) {}
  void on_data_available(DataReader* reader) override {
    ros::Twist t;
    SampleInfo info;
    while (reader->take_next_sample(&t, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      std::lock_guard<std::mutex> lock(robot_.m);
      const std::string tw = "[" + num(t.linear.x) + "," + num(t.linear.y) + "," + num(t.linear.z) + "," +
                             num(t.angular.x) + "," + num(t.angular.y) + "," + num(t.angular.z) + "]";
      if (!robot_.ready()) {
        robot_.ignored++;
        emit("{\"event\":\"cmd_vel_ignored\",\"count\":" + std::to_string(robot_.ignored) +
             ",\"why\":\"not claimed, powered on and standing\",\"twist\":" + tw +
             ",\"t_s\":" + num(since_start()) + "}");
        continue;
      }
      robot_.obeyed++;
      if (robot_.obeyed == 1) {
        emit("{\"event\":\"first_cmd_vel_obeyed\",\"twist\":" + tw + ",\"t_s\":" + num(since_start()) + "}");
      }
      robot_.cmd = t;
      robot_.cmd_time = std::chrono::steady_clock::now();
      robot_.have_cmd = true;
    }
  }

 private:
  Robot& robot_;
};

struct PendingRequest {
  SampleIdentity identity;  // what the reply's related_sample_identity must carry
  std::chrono::steady_clock::time_point received;
};

class RequestListener : public MatchListener {
 public:
  explicit RequestListener(std::string topic) : MatchListener(std::move(topic)) {}
  void on_data_available(DataReader* reader) override {
    ros::TriggerRequest req;
    SampleInfo info;
    while (reader->take_next_sample(&req, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      PendingRequest p;
      p.identity = info.sample_identity;
      if (info.related_sample_identity.writer_guid() != GUID_t::unknown()) {
        p.identity.writer_guid() = info.related_sample_identity.writer_guid();
      }
      p.received = std::chrono::steady_clock::now();
      std::lock_guard<std::mutex> lock(m_);
      queue_.push_back(p);
    }
  }
  bool pop(PendingRequest& out) {
    std::lock_guard<std::mutex> lock(m_);
    if (queue_.empty()) return false;
    out = queue_.front();
    queue_.pop_front();
    return true;
  }
  void push_front(const PendingRequest& p) {
    std::lock_guard<std::mutex> lock(m_);
    queue_.push_front(p);
  }

 private:
  std::mutex m_;
  std::deque<PendingRequest> queue_;
};

struct Service {
  std::string name;  // claim, power_on, ...
  std::unique_ptr<RequestListener> req_listener;
  std::unique_ptr<MatchListener> rep_listener;
  DataReader* reader = nullptr;
  DataWriter* writer = nullptr;
  int calls = 0;
};

std::string guid_str(const GUID_t& g) {
  std::ostringstream o;
  o << g;
  return o.str();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s DOMAIN_ID DURATION_S\n", argv[0]);
    return 2;
  }
  const int domain = std::atoi(argv[1]);
  const double duration_s = std::atof(argv[2]);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  const std::string ns = std::string("/") + kNs;

  // ---- Participant: UDPv4 on 127.0.0.1 only ----
  DomainParticipantQos pqos = PARTICIPANT_QOS_DEFAULT;
  pqos.name("spot_ros2_fastdds_peer");
  pqos.transport().use_builtin_transports = false;
  auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
  udp->interfaceWhiteList.push_back("127.0.0.1");
  pqos.transport().user_transports.push_back(udp);
  const std::string enclave = "enclave=/;";  // what rmw_fastrtps puts in the participant user data
  pqos.user_data().data_vec(std::vector<eprosima::fastrtps::rtps::octet>(enclave.begin(), enclave.end()));
  DomainParticipant* dp = DomainParticipantFactory::get_instance()->create_participant(domain, pqos);
  if (dp == nullptr) {
    std::fprintf(stderr, "cannot create the Fast DDS participant on domain %d\n", domain);
    return 1;
  }
  Publisher* pub = dp->create_publisher(PUBLISHER_QOS_DEFAULT);
  Subscriber* sub = dp->create_subscriber(SUBSCRIBER_QOS_DEFAULT);

  // ---- Types ----
  TypeSupport odom_t(new ros::RosType<ros::Odometry>("nav_msgs::msg::dds_::Odometry_", 2048));
  TypeSupport twist_t(new ros::RosType<ros::Twist>("geometry_msgs::msg::dds_::Twist_", 64));
  TypeSupport tf_t(new ros::RosType<ros::TFMessage>("tf2_msgs::msg::dds_::TFMessage_", 4096));
  TypeSupport info_t(new ros::RosType<ros::CameraInfo>("sensor_msgs::msg::dds_::CameraInfo_", 1024));
  TypeSupport image_t(new ros::RosType<ros::Image>("sensor_msgs::msg::dds_::Image_", kW * kH * 3 + 256));
  TypeSupport req_t(new ros::RosType<ros::TriggerRequest>("std_srvs::srv::dds_::Trigger_Request_", 8));
  TypeSupport rep_t(new ros::RosType<ros::TriggerResponse>("std_srvs::srv::dds_::Trigger_Response_", 512));
  for (TypeSupport* t : {&odom_t, &twist_t, &tf_t, &info_t, &image_t, &req_t, &rep_t}) {
    if (t->register_type(dp) != ReturnCode_t::RETCODE_OK) {
      std::fprintf(stderr, "cannot register type %s\n", t->get_type_name().c_str());
      return 1;
    }
  }

  // The driver's writers: reliable + transient_local (spot_driver middleware_handle_base.hpp),
  // keep-last 1; large images go through Fast DDS's asynchronous publish mode, as
  // rmw_fastrtps_cpp does by default in Humble.
  auto driver_writer_qos = [](bool large) {
    DataWriterQos q = DATAWRITER_QOS_DEFAULT;
    q.reliability().kind = RELIABLE_RELIABILITY_QOS;
    q.durability().kind = TRANSIENT_LOCAL_DURABILITY_QOS;
    q.history().kind = KEEP_LAST_HISTORY_QOS;
    q.history().depth = 1;
    q.endpoint().history_memory_policy = eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
    q.data_sharing().off();
    if (large) q.publish_mode().kind = ASYNCHRONOUS_PUBLISH_MODE;
    return q;
  };
  std::vector<std::unique_ptr<MatchListener>> listeners;
  auto make_writer = [&](const std::string& ros_topic, TypeSupport& type, const DataWriterQos& q) {
    const std::string dds_topic = "rt" + ros_topic;
    Topic* topic = dp->create_topic(dds_topic, type.get_type_name(), TOPIC_QOS_DEFAULT);
    listeners.push_back(std::make_unique<MatchListener>(dds_topic));
    DataWriter* w = topic ? pub->create_datawriter(topic, q, listeners.back().get()) : nullptr;
    if (w == nullptr) {
      std::fprintf(stderr, "cannot create a writer on %s\n", dds_topic.c_str());
      std::exit(1);
    }
    return w;
  };

  DataWriter* odom_w = make_writer(ns + "/odometry", odom_t, driver_writer_qos(false));
  DataWriterQos tf_static_qos = driver_writer_qos(false);  // ROS tf_static: reliable, transient_local, depth 1
  DataWriter* tf_w = make_writer("/tf_static", tf_t, tf_static_qos);
  std::vector<DataWriter*> info_w, image_w;
  for (const auto& cam : kCameras) {
    const std::string base = ns + "/camera/" + cam.name;
    info_w.push_back(make_writer(base + "/camera_info", info_t, driver_writer_qos(false)));
    image_w.push_back(make_writer(base + "/image", image_t, driver_writer_qos(true)));
  }

  // cmd_vel: the driver's rclpy subscription with depth 1 (reliable, volatile).
  Robot robot;
  const std::string cmd_topic = "rt" + ns + "/cmd_vel";
  Topic* cmd_topic_p = dp->create_topic(cmd_topic, twist_t.get_type_name(), TOPIC_QOS_DEFAULT);
  DataReaderQos cmd_q = DATAREADER_QOS_DEFAULT;
  cmd_q.reliability().kind = RELIABLE_RELIABILITY_QOS;
  cmd_q.durability().kind = VOLATILE_DURABILITY_QOS;
  cmd_q.history().kind = KEEP_LAST_HISTORY_QOS;
  cmd_q.history().depth = 1;
  CmdVelListener cmd_listener(cmd_topic, robot);
  DataReader* cmd_r = sub->create_datareader(cmd_topic_p, cmd_q, &cmd_listener);
  if (cmd_r == nullptr) {
    std::fprintf(stderr, "cannot create the cmd_vel reader\n");
    return 1;
  }

  // Services: the rmw default service QoS (reliable, volatile, keep-last 10) on both topics.
  std::vector<std::unique_ptr<Service>> services;
  for (const char* name : {"claim", "power_on", "stand", "sit", "release"}) {
    auto s = std::make_unique<Service>();
    s->name = name;
    const std::string rq = "rq" + ns + "/" + name + "Request";
    const std::string rr = "rr" + ns + "/" + name + "Reply";
    Topic* rq_t = dp->create_topic(rq, req_t.get_type_name(), TOPIC_QOS_DEFAULT);
    Topic* rr_t = dp->create_topic(rr, rep_t.get_type_name(), TOPIC_QOS_DEFAULT);
    DataReaderQos rq_q = DATAREADER_QOS_DEFAULT;
    rq_q.reliability().kind = RELIABLE_RELIABILITY_QOS;
    rq_q.durability().kind = VOLATILE_DURABILITY_QOS;
    rq_q.history().kind = KEEP_LAST_HISTORY_QOS;
    rq_q.history().depth = 10;
    DataWriterQos rr_q = DATAWRITER_QOS_DEFAULT;
    rr_q.reliability().kind = RELIABLE_RELIABILITY_QOS;
    rr_q.durability().kind = VOLATILE_DURABILITY_QOS;
    rr_q.history().kind = KEEP_LAST_HISTORY_QOS;
    rr_q.history().depth = 10;
    rr_q.data_sharing().off();
    s->req_listener = std::make_unique<RequestListener>(rq);
    s->rep_listener = std::make_unique<MatchListener>(rr);
    s->reader = rq_t ? sub->create_datareader(rq_t, rq_q, s->req_listener.get()) : nullptr;
    s->writer = rr_t ? pub->create_datawriter(rr_t, rr_q, s->rep_listener.get()) : nullptr;
    if (s->reader == nullptr || s->writer == nullptr) {
      std::fprintf(stderr, "cannot create the endpoints of service %s\n", name);
      return 1;
    }
    services.push_back(std::move(s));
  }

  // ---- /tf_static, once ----
  {
    ros::TFMessage tf;
    std::string mounts = "[";
    for (const auto& cam : kCameras) {
      ros::TransformStamped t;
      t.header.stamp = wall_stamp();
      t.header.frame_id = std::string(kNs) + "/body";
      t.child_frame_id = std::string(kNs) + "/" + cam.name + "_fisheye";
      t.translation = {cam.x, cam.y, cam.z};
      const Q q = camera_rotation(cam);
      t.rotation = {q.x, q.y, q.z, q.w};
      tf.transforms.push_back(t);
      if (mounts.size() > 1) mounts += ",";
      mounts += "{\"frame\":\"" + t.child_frame_id + "\",\"xyz\":[" + num(cam.x) + "," + num(cam.y) + "," +
                num(cam.z) + "],\"yaw_deg\":" + num(cam.yaw_deg) + ",\"pitch_down_deg\":" +
                num(cam.pitch_down_deg) + ",\"roll_deg\":" + num(cam.roll_deg) + ",\"quat_xyzw\":[" +
                num(q.x) + "," + num(q.y) + "," + num(q.z) + "," + num(q.w) + "]}";
    }
    mounts += "]";
    emit("{\"event\":\"start\",\"domain\":" + std::to_string(domain) + ",\"duration_s\":" + num(duration_s) +
         ",\"guid_prefix\":\"" + guid_str(dp->guid()) + "\",\"camera_mounts\":" + mounts + "}");
    tf_w->write(&tf);
  }

  // ---- Camera messages (one image buffer per camera, restamped each time) ----
  std::vector<ros::CameraInfo> infos;
  std::vector<ros::Image> images;
  for (const auto& cam : kCameras) {
    ros::CameraInfo ci;
    ci.header.frame_id = std::string(kNs) + "/" + cam.name + "_fisheye";
    ci.height = kH;
    ci.width = kW;
    ci.distortion_model = "plumb_bob";
    ci.d.assign(5, 0.0);
    ci.k = {kFx, 0, kCx, 0, kFy, kCy, 0, 0, 1};
    ci.r = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    ci.p = {kFx, 0, kCx, 0, 0, kFy, kCy, 0, 0, 0, 1, 0};
    infos.push_back(ci);
    ros::Image im;
    im.header.frame_id = ci.header.frame_id;
    im.height = kH;
    im.width = kW;
    im.encoding = "bgr8";
    im.step = kW * 3;
    im.data.resize(static_cast<size_t>(kW) * kH * 3);
    // B = u mod 256, G = v mod 256, R = 200: the channel order matters for the luma.
    for (uint32_t v = 0; v < kH; ++v) {
      for (uint32_t u = 0; u < kW; ++u) {
        uint8_t* px = &im.data[(static_cast<size_t>(v) * kW + u) * 3];
        px[0] = static_cast<uint8_t>(u % 256);
        px[1] = static_cast<uint8_t>(v % 256);
        px[2] = 200;
      }
    }
    images.push_back(std::move(im));
  }

  // ---- Main loop: odometry at 50 Hz, cameras every 10th tick, service replies ----
  double x = 0, y = 0, yaw = 0, distance = 0;
  const double dt = 1.0 / kOdomRateHz;
  auto next = std::chrono::steady_clock::now();
  uint64_t tick = 0;
  while (!g_stop && since_start() < duration_s) {
    double v = 0, w = 0;
    {
      std::lock_guard<std::mutex> lock(robot.m);
      const double age = std::chrono::duration<double>(std::chrono::steady_clock::now() - robot.cmd_time).count();
      if (robot.have_cmd && robot.ready() && age < kCmdDurationS) {
        v = robot.cmd.linear.x;
        w = robot.cmd.angular.z;
      }
    }
    x += v * std::cos(yaw) * dt;
    y += v * std::sin(yaw) * dt;
    yaw += w * dt;
    distance += std::fabs(v) * dt;

    ros::Odometry o;
    o.header.stamp = wall_stamp();
    o.header.frame_id = std::string(kNs) + "/odom";
    o.child_frame_id = std::string(kNs) + "/body";
    o.position = {x, y, 0};
    o.orientation = {0, 0, std::sin(yaw / 2), std::cos(yaw / 2)};
    for (int i = 0; i < 6; ++i) o.pose_covariance[i * 7] = kPoseCovDiag[i];
    o.twist.linear.x = v;
    o.twist.angular.z = w;
    odom_w->write(&o);

    if (tick % kCameraEveryNthTick == 0) {
      const ros::Time stamp = wall_stamp();
      for (size_t i = 0; i < images.size(); ++i) {
        infos[i].header.stamp = stamp;
        images[i].header.stamp = stamp;
        info_w[i]->write(&infos[i]);
        image_w[i]->write(&images[i]);
      }
    }

    for (auto& s : services) {
      PendingRequest p;
      while (s->req_listener->pop(p)) {
        // Like rmw_fastrtps, do not answer into the void: wait (here: up to 1 s, without
        // blocking the loop) until the reply writer has matched a reader.
        const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - p.received).count();
        if (s->rep_listener->matched() == 0 && waited < 1.0) {
          s->req_listener->push_front(p);
          break;
        }
        ros::TriggerResponse resp;
        {
          std::lock_guard<std::mutex> lock(robot.m);
          if (s->name == "claim") {
            robot.claimed = true;
            resp = {true, "Claimed the robot (lease and E-Stop keep-alive)"};
          } else if (s->name == "power_on") {
            resp = robot.claimed ? ros::TriggerResponse{true, "Powered on"}
                                 : ros::TriggerResponse{false, "Not claimed: call claim first"};
            robot.powered = robot.claimed;
          } else if (s->name == "stand") {
            resp = robot.powered ? ros::TriggerResponse{true, "Standing"}
                                 : ros::TriggerResponse{false, "Not powered on: call power_on first"};
            robot.standing = robot.powered;
          } else if (s->name == "sit") {
            robot.standing = false;
            resp = {true, "Sitting"};
          } else {  // release
            robot.claimed = robot.powered = robot.standing = false;
            resp = {true, "Released the lease"};
          }
        }
        s->calls++;
        WriteParams wp;
        wp.related_sample_identity(p.identity);
        const bool sent = s->writer->write(&resp, wp);
        emit("{\"event\":\"service_call\",\"service\":\"" + ns + "/" + s->name + "\",\"success\":" +
             (resp.success ? "true" : "false") + ",\"message\":\"" + resp.message + "\",\"reply_sent\":" +
             (sent ? "true" : "false") + ",\"request_writer\":\"" + guid_str(p.identity.writer_guid()) +
             "\",\"request_seq\":" + std::to_string(p.identity.sequence_number().to64long()) +
             ",\"t_s\":" + num(since_start()) + "}");
      }
    }

    ++tick;
    next += std::chrono::microseconds(static_cast<int64_t>(dt * 1e6));
    std::this_thread::sleep_until(next);
  }

  uint64_t obeyed, ignored;
  {
    std::lock_guard<std::mutex> lock(robot.m);
    obeyed = robot.obeyed;
    ignored = robot.ignored;
  }
  std::string calls = "{";
  for (const auto& s : services) {
    if (calls.size() > 1) calls += ",";
    calls += "\"" + s->name + "\":" + std::to_string(s->calls);
  }
  calls += "}";
  emit("{\"event\":\"summary\",\"distance_m\":" + num(distance) + ",\"pose\":[" + num(x) + "," + num(y) + "," +
       num(yaw) + "],\"cmd_vel_obeyed\":" + std::to_string(obeyed) + ",\"cmd_vel_ignored\":" +
       std::to_string(ignored) + ",\"services_called\":" + calls + ",\"signal\":" + (g_stop ? "true" : "false") +
       ",\"t_s\":" + num(since_start()) + "}");

  dp->delete_contained_entities();
  DomainParticipantFactory::get_instance()->delete_participant(dp);
  return 0;
}
