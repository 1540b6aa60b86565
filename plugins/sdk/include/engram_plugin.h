/*
 * engram_plugin.h - the engram learner plugin C ABI, version 1.
 *
 * Mirrors plugins/sdk/src/abi.rs exactly; the test plugins/sdk/tests/c_header.rs compiles a C
 * plugin against this header, loads it with the Rust host and compares every size and offset.
 *
 * A plugin is a shared library exporting:
 *
 *   uint32_t engram_plugin_abi_version(void);                 handshake, called first
 *   const EngramPluginVTable *engram_plugin_entry(void);      static vtable
 *
 * The host refuses a plugin whose handshake differs from ENGRAM_PLUGIN_ABI_VERSION before it
 * calls anything else. The vtable only grows by appending fields; `struct_size` says how many
 * the plugin has. Libraries are never unloaded, so the vtable and its strings may be static.
 *
 * Every function returns ENGRAM_OK (0) or an ENGRAM_ERR_* code. On error it may store a
 * NUL-terminated message it allocated in *out_error (when out_error is not NULL); the host
 * copies it and passes it to free_error. The checkpoint buffer returned by save is freed by
 * free_buffer. Memory is always freed by the side that allocated it. Never let a C++
 * exception cross these functions: catch it and return ENGRAM_ERR_PANIC.
 *
 * A learner handle is used by one thread at a time but may move between threads; different
 * handles may be used from different threads at the same time.
 */
#ifndef ENGRAM_PLUGIN_H
#define ENGRAM_PLUGIN_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* The ABI version of this header. */
#define ENGRAM_PLUGIN_ABI_VERSION 1u
/* Most actions any learner can have (the feasibility mask is 32 bits). */
#define ENGRAM_MAX_ACTIONS 32u

/* Success. */
#define ENGRAM_OK 0
/* The learner reported an error (bad configuration, corrupt checkpoint, ...). */
#define ENGRAM_ERR_LEARNER 1
/* The learner panicked (Rust) or threw (C++). */
#define ENGRAM_ERR_PANIC 2
/* An argument broke the contract: a null pointer, a length that does not match the spec. */
#define ENGRAM_ERR_INVALID_ARGUMENT 3
/* The learner failed in an earlier call and refuses further work; destroy it. */
#define ENGRAM_ERR_POISONED 4
/* The learner does not offer this optional operation (export_c). */
#define ENGRAM_ERR_UNSUPPORTED 5

/* The problem a learner is created for. */
typedef struct EngramLearnerSpec {
    uint32_t n_actions;    /* 1..=max_actions; action values are this long */
    uint32_t n_categories; /* values an observation's category can take */
    uint32_t vector_len;   /* length of an observation's vector */
    uint32_t reserved;     /* always 0 */
    uint64_t seed;         /* seed for every random choice */
} EngramLearnerSpec;

/* One observation: an ARAVQ event. */
typedef struct EngramObservation {
    uint32_t category;    /* winning model vector, 0..n_categories */
    uint32_t vector_len;  /* equals the spec's vector_len */
    const float *vector;  /* the model vector; NULL only when vector_len is 0 */
} EngramObservation;

/* One step of an episode. */
typedef struct EngramTransition {
    EngramObservation observation; /* o_t */
    uint32_t feasible;             /* bit k set when action k was feasible at o_t */
    uint32_t action;               /* a_t, the action executed */
    float reward;                  /* r_{t+1}, the reward that followed */
    uint32_t terminal;             /* 1 when the episode ended after this step */
} EngramTransition;

/* Bytes allocated by the plugin (a checkpoint), returned to its free_buffer. */
typedef struct EngramBuffer {
    uint8_t *data; /* NULL when len is 0 */
    size_t len;
} EngramBuffer;

/* A learner's C export: the weights header part, the source part, the <math.h> functions
 * the source calls (one per line) and where it may differ from the learner (one per line). */
typedef struct EngramCExport {
    EngramBuffer header;
    EngramBuffer source;
    EngramBuffer libm;
    EngramBuffer notes;
} EngramCExport;

/* The plugin's description and functions. Append-only. */
typedef struct EngramPluginVTable {
    size_t struct_size;      /* sizeof(EngramPluginVTable) as the plugin was compiled */
    uint32_t abi_version;    /* ENGRAM_PLUGIN_ABI_VERSION */
    uint32_t max_actions;    /* 1..=ENGRAM_MAX_ACTIONS */
    const char *name;        /* NUL-terminated UTF-8, what `--learner NAME` matches */
    const char *version;     /* NUL-terminated UTF-8 */
    const char *description; /* NUL-terminated UTF-8, one line */

    /* A learner for *spec configured by the UTF-8 text config[0..config_len) (empty means
     * defaults), stored in *out_handle. */
    int32_t (*create)(const EngramLearnerSpec *spec, const uint8_t *config, size_t config_len,
                      void **out_handle, char **out_error);
    /* Frees a learner; a NULL handle is ignored. */
    void (*destroy)(void *handle);
    /* Resets the per-episode state (recurrent activations, eligibility traces). */
    int32_t (*begin_episode)(void *handle, char **out_error);
    /* Advances the state by *observation and writes n_values (== n_actions) action values.
     * Does not learn. */
    int32_t (*action_values)(void *handle, const EngramObservation *observation,
                             uint32_t feasible, float *values, size_t n_values,
                             char **out_error);
    /* Advances the state by the transition's observation, writes the action values there,
     * learns from the step and stores the TD error of the update it completed (or 0) in
     * *out_td_error. */
    int32_t (*learn)(void *handle, const EngramTransition *transition, float *values,
                     size_t n_values, float *out_td_error, char **out_error);
    /* The checkpoint (everything needed to continue) in a buffer freed by free_buffer. */
    int32_t (*save)(void *handle, EngramBuffer *out_buffer, char **out_error);
    /* Restores a checkpoint written by save of the same learner. */
    int32_t (*load)(void *handle, const uint8_t *data, size_t len, char **out_error);
    /* Frees a message stored in an out_error; NULL is ignored. */
    void (*free_error)(char *message);
    /* Frees a buffer returned by save or export_c. */
    void (*free_buffer)(EngramBuffer buffer);

    /* Optional (SDK 0.3; NULL: none, and a host reads it only when struct_size covers it):
     * the learner's acting half as C99 for a microcontroller, four UTF-8 buffers freed by
     * free_buffer (the contract: engram_plugin::CExport). ENGRAM_ERR_UNSUPPORTED: none. */
    int32_t (*export_c)(void *handle, EngramCExport *out_export, char **out_error);
} EngramPluginVTable;

/* The two exports every plugin defines. */
uint32_t engram_plugin_abi_version(void);
const EngramPluginVTable *engram_plugin_entry(void);

#ifdef __cplusplus
}
#endif

#endif /* ENGRAM_PLUGIN_H */
