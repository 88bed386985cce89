/*
 * The FMI 2.0 co-simulation ABI for ShellTire's C layer (fmi2.c) and the test host.
 *
 * Built with SHELLTIRE_OFFICIAL_FMI2_HEADERS defined (fmu/native/build.py does, where
 * fmpy is installed), this includes the standard's own headers, fmi2Functions.h and
 * friends as fmpy ships them in fmpy/c-code, so the compiler checks every definition
 * in fmi2.c against the official prototypes.  Without them, the declarations below
 * stand in:
 *
 * ShellTire's own declarations of the FMI 2.0 co-simulation ABI.
 *
 * Written from the FMI 2.0 specification's description of the C interface
 * (types, enumerations, callback structure, function signatures).  Only what
 * the co-simulation layer in fmi2.c needs is declared.  The FMI functions are
 * exported without a name prefix (FMI2_FUNCTION_PREFIX not used), as a
 * dynamically loaded FMU binary must be.
 */
#ifndef SHELLTIRE_FMI2_ABI_H
#define SHELLTIRE_FMI2_ABI_H

#if defined(SHELLTIRE_OFFICIAL_FMI2_HEADERS)
#include "fmi2Functions.h"
#else

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Platform-dependent types of the "default" platform. */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;

#define SHELLTIRE_FMI2_TRUE 1
#define SHELLTIRE_FMI2_FALSE 0

typedef enum {
    fmi2OK = 0,
    fmi2Warning = 1,
    fmi2Discard = 2,
    fmi2Error = 3,
    fmi2Fatal = 4,
    fmi2Pending = 5
} fmi2Status;

typedef enum {
    fmi2ModelExchange = 0,
    fmi2CoSimulation = 1
} fmi2Type;

typedef enum {
    fmi2DoStepStatus = 0,
    fmi2PendingStatus = 1,
    fmi2LastSuccessfulTime = 2,
    fmi2Terminated = 3
} fmi2StatusKind;

/* Callbacks handed over by the importer in fmi2Instantiate.  The logger's
 * message is a printf-style format; the remaining arguments are variadic. */
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment env,
                                   fmi2String instanceName,
                                   fmi2Status status,
                                   fmi2String category,
                                   fmi2String message, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t nobj, size_t size);
typedef void (*fmi2CallbackFreeMemory)(void *obj);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment env, fmi2Status status);

typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#if defined(__GNUC__)
#define SHELLTIRE_FMI2_EXPORT __attribute__((visibility("default")))
#else
#define SHELLTIRE_FMI2_EXPORT
#endif

/* Common functions */
SHELLTIRE_FMI2_EXPORT const char *fmi2GetTypesPlatform(void);
SHELLTIRE_FMI2_EXPORT const char *fmi2GetVersion(void);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn,
                                                     size_t nCategories, const fmi2String categories[]);
SHELLTIRE_FMI2_EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                                    fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                                    const fmi2CallbackFunctions *functions,
                                                    fmi2Boolean visible, fmi2Boolean loggingOn);
SHELLTIRE_FMI2_EXPORT void fmi2FreeInstance(fmi2Component c);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                                                     fmi2Real tolerance, fmi2Real startTime,
                                                     fmi2Boolean stopTimeDefined, fmi2Real stopTime);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2Terminate(fmi2Component c);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2Reset(fmi2Component c);

SHELLTIRE_FMI2_EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                             fmi2Real value[]);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                fmi2Integer value[]);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                fmi2Boolean value[]);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                               fmi2String value[]);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                             const fmi2Real value[]);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                const fmi2Integer value[]);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                const fmi2Boolean value[]);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                               const fmi2String value[]);

SHELLTIRE_FMI2_EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate,
                                                            size_t *size);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                                       fmi2Byte serializedState[], size_t size);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                                         size_t size, fmi2FMUstate *FMUstate);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c,
                                                              const fmi2ValueReference vUnknown_ref[],
                                                              size_t nUnknown,
                                                              const fmi2ValueReference vKnown_ref[],
                                                              size_t nKnown, const fmi2Real dvKnown[],
                                                              fmi2Real dvUnknown[]);

/* Co-simulation functions */
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                                             size_t nvr, const fmi2Integer order[],
                                                             const fmi2Real value[]);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                                              size_t nvr, const fmi2Integer order[],
                                                              fmi2Real value[]);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                            fmi2Real communicationStepSize,
                                            fmi2Boolean noSetFMUStatePriorToCurrentPoint);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2CancelStep(fmi2Component c);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s,
                                                      fmi2Integer *value);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s,
                                                      fmi2Boolean *value);
SHELLTIRE_FMI2_EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s,
                                                     fmi2String *value);

#ifdef __cplusplus
}
#endif

#endif /* SHELLTIRE_OFFICIAL_FMI2_HEADERS */
#endif /* SHELLTIRE_FMI2_ABI_H */
