/*
 * A learner plugin written in C against include/engram_plugin.h: the proof that a C author can
 * write one, and (through engram_test_layout) the check that the header matches the Rust ABI.
 *
 * The learner keeps one value per action; learning moves the taken action's value halfway to
 * the reward and returns reward - old value. The configuration must be empty or "halve=0"
 * (then the value jumps all the way to the reward).
 */
#include <stdlib.h>
#include <string.h>

#include "engram_plugin.h"

typedef struct CLearner {
    uint32_t n_actions;
    uint32_t vector_len;
    float rate;
    float values[ENGRAM_MAX_ACTIONS];
} CLearner;

static void set_error(char **out_error, const char *message) {
    if (out_error == NULL) return;
    size_t n = strlen(message) + 1;
    char *copy = malloc(n);
    if (copy != NULL) memcpy(copy, message, n);
    *out_error = copy;
}

static int32_t c_create(const EngramLearnerSpec *spec, const uint8_t *config, size_t config_len,
                        void **out_handle, char **out_error) {
    if (spec == NULL || out_handle == NULL) {
        set_error(out_error, "null spec or out_handle");
        return ENGRAM_ERR_INVALID_ARGUMENT;
    }
    float rate = 0.5f;
    if (config_len == 8 && memcmp(config, "halve=0\n", 8) == 0) {
        rate = 1.0f;
    } else if (config_len == 7 && memcmp(config, "halve=0", 7) == 0) {
        rate = 1.0f;
    } else if (config_len != 0) {
        set_error(out_error, "c-halfway takes no configuration except halve=0");
        return ENGRAM_ERR_LEARNER;
    }
    CLearner *learner = calloc(1, sizeof(CLearner));
    if (learner == NULL) {
        set_error(out_error, "out of memory");
        return ENGRAM_ERR_LEARNER;
    }
    learner->n_actions = spec->n_actions;
    learner->vector_len = spec->vector_len;
    learner->rate = rate;
    *out_handle = learner;
    return ENGRAM_OK;
}

static void c_destroy(void *handle) { free(handle); }

static int32_t c_begin_episode(void *handle, char **out_error) {
    if (handle == NULL) {
        set_error(out_error, "null handle");
        return ENGRAM_ERR_INVALID_ARGUMENT;
    }
    return ENGRAM_OK;
}

static int32_t check(const CLearner *l, const EngramObservation *o, const float *values,
                     size_t n, char **out_error) {
    if (l == NULL || o == NULL || values == NULL) {
        set_error(out_error, "null argument");
        return ENGRAM_ERR_INVALID_ARGUMENT;
    }
    if (n != l->n_actions || o->vector_len != l->vector_len) {
        set_error(out_error, "length does not match the spec");
        return ENGRAM_ERR_INVALID_ARGUMENT;
    }
    return ENGRAM_OK;
}

static int32_t c_action_values(void *handle, const EngramObservation *observation,
                               uint32_t feasible, float *values, size_t n_values,
                               char **out_error) {
    (void)feasible;
    CLearner *l = handle;
    int32_t code = check(l, observation, values, n_values, out_error);
    if (code != ENGRAM_OK) return code;
    memcpy(values, l->values, n_values * sizeof(float));
    return ENGRAM_OK;
}

static int32_t c_learn(void *handle, const EngramTransition *t, float *values, size_t n_values,
                       float *out_td_error, char **out_error) {
    CLearner *l = handle;
    if (t == NULL || out_td_error == NULL) {
        set_error(out_error, "null transition or out_td_error");
        return ENGRAM_ERR_INVALID_ARGUMENT;
    }
    int32_t code = check(l, &t->observation, values, n_values, out_error);
    if (code != ENGRAM_OK) return code;
    if (t->action >= l->n_actions) {
        set_error(out_error, "action out of range");
        return ENGRAM_ERR_INVALID_ARGUMENT;
    }
    memcpy(values, l->values, n_values * sizeof(float));
    float td = t->reward - l->values[t->action];
    l->values[t->action] += l->rate * td;
    *out_td_error = td;
    return ENGRAM_OK;
}

static int32_t c_save(void *handle, EngramBuffer *out_buffer, char **out_error) {
    CLearner *l = handle;
    if (l == NULL || out_buffer == NULL) {
        set_error(out_error, "null argument");
        return ENGRAM_ERR_INVALID_ARGUMENT;
    }
    size_t len = l->n_actions * sizeof(float);
    uint8_t *data = malloc(len);
    if (data == NULL) {
        set_error(out_error, "out of memory");
        return ENGRAM_ERR_LEARNER;
    }
    memcpy(data, l->values, len);
    out_buffer->data = data;
    out_buffer->len = len;
    return ENGRAM_OK;
}

static int32_t c_load(void *handle, const uint8_t *data, size_t len, char **out_error) {
    CLearner *l = handle;
    if (l == NULL) {
        set_error(out_error, "null handle");
        return ENGRAM_ERR_INVALID_ARGUMENT;
    }
    if (len != l->n_actions * sizeof(float)) {
        set_error(out_error, "checkpoint has the wrong length");
        return ENGRAM_ERR_LEARNER;
    }
    memcpy(l->values, data, len);
    return ENGRAM_OK;
}

static void c_free_error(char *message) { free(message); }

static void c_free_buffer(EngramBuffer buffer) { free(buffer.data); }

static const EngramPluginVTable VTABLE = {
    .struct_size = sizeof(EngramPluginVTable),
    .abi_version = ENGRAM_PLUGIN_ABI_VERSION,
    .max_actions = ENGRAM_MAX_ACTIONS,
    .name = "c-halfway",
    .version = "0.1.0",
    .description = "a C learner: each value moves halfway to the reward",
    .create = c_create,
    .destroy = c_destroy,
    .begin_episode = c_begin_episode,
    .action_values = c_action_values,
    .learn = c_learn,
    .save = c_save,
    .load = c_load,
    .free_error = c_free_error,
    .free_buffer = c_free_buffer,
};

uint32_t engram_plugin_abi_version(void) { return ENGRAM_PLUGIN_ABI_VERSION; }

const EngramPluginVTable *engram_plugin_entry(void) { return &VTABLE; }

#define S(T) sizeof(T)
#define O(T, f) offsetof(T, f)

/* Every size and offset of the header's types, in the order tests/c_header.rs lists them. */
size_t engram_test_layout(size_t *out, size_t capacity) {
    const size_t layout[] = {
        S(EngramLearnerSpec), O(EngramLearnerSpec, n_actions), O(EngramLearnerSpec, n_categories),
        O(EngramLearnerSpec, vector_len), O(EngramLearnerSpec, reserved),
        O(EngramLearnerSpec, seed),
        S(EngramObservation), O(EngramObservation, category), O(EngramObservation, vector_len),
        O(EngramObservation, vector),
        S(EngramTransition), O(EngramTransition, observation), O(EngramTransition, feasible),
        O(EngramTransition, action), O(EngramTransition, reward), O(EngramTransition, terminal),
        S(EngramBuffer), O(EngramBuffer, data), O(EngramBuffer, len),
        S(EngramPluginVTable), O(EngramPluginVTable, struct_size),
        O(EngramPluginVTable, abi_version), O(EngramPluginVTable, max_actions),
        O(EngramPluginVTable, name), O(EngramPluginVTable, version),
        O(EngramPluginVTable, description), O(EngramPluginVTable, create),
        O(EngramPluginVTable, destroy), O(EngramPluginVTable, begin_episode),
        O(EngramPluginVTable, action_values), O(EngramPluginVTable, learn),
        O(EngramPluginVTable, save), O(EngramPluginVTable, load),
        O(EngramPluginVTable, free_error), O(EngramPluginVTable, free_buffer),
        O(EngramPluginVTable, export_c), S(EngramCExport), O(EngramCExport, source),
        O(EngramCExport, notes),
        ENGRAM_PLUGIN_ABI_VERSION, ENGRAM_MAX_ACTIONS, ENGRAM_OK, ENGRAM_ERR_LEARNER,
        ENGRAM_ERR_PANIC, ENGRAM_ERR_INVALID_ARGUMENT, ENGRAM_ERR_POISONED,
        ENGRAM_ERR_UNSUPPORTED,
    };
    size_t n = sizeof(layout) / sizeof(layout[0]);
    for (size_t i = 0; i < n && i < capacity; i++) out[i] = layout[i];
    return n;
}
