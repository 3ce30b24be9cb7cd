/* output: placeholder */
typedef int output_placeholder_t;
