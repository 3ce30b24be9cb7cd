/* presets: placeholder */
typedef int presets_placeholder_t;
