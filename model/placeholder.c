/* placeholder */ typedef int model_placeholder_t;
