/* route: placeholder */
typedef int route_placeholder_t;
