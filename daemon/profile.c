/* profile: placeholder */
typedef int profile_placeholder_t;
