/* The parts of Debian's libapriltag 3.3 that brule binds (see build.rs). Headers include their
 * "common/..." siblings relative to themselves, so <apriltag/...> works with no -I flag. */
#include <apriltag/apriltag.h>
#include <apriltag/tag16h5.h>
#include <apriltag/tag25h9.h>
#include <apriltag/tag36h11.h>
#include <apriltag/tagCircle21h7.h>
#include <apriltag/tagStandard41h12.h>
#include <apriltag/tagStandard52h13.h>
#include <apriltag/common/image_u8.h>
#include <apriltag/common/zarray.h>
#include <apriltag/common/matd.h>
