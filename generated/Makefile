# Hand-written (shipped in the flexarm_sym package, copied by `flexarm codegen`). Builds the
# libraries (the generated code and the plain controller API), the examples, and runs the C
# tests. Needs only a C99 compiler and make; PARAMS (flexarm_params.mk) names this folder's p.
CC ?= gcc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -pedantic -Werror -Wno-unused-parameter -ffp-contract=off
SANITIZE = -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all
FUZZ_CASES = 100000
FUZZ_SEED = 1
TS = 2.5e-4
include flexarm_params.mk

all: libflexarm.a libflexarm_f.a flexarm_main flexarm_sil

flexarm.o: flexarm.c flexarm.h
	$(CC) $(CFLAGS) -c flexarm.c -o $@

flexarm_f.o: flexarm_f.c flexarm_f.h
	$(CC) $(CFLAGS) -c flexarm_f.c -o $@

flexarm_controller.o: flexarm_controller.c flexarm_controller_impl.h flexarm_controller.h flexarm_constants.h flexarm.h
	$(CC) $(CFLAGS) -c flexarm_controller.c -o $@

flexarm_f_controller.o: flexarm_f_controller.c flexarm_controller_impl.h flexarm_controller.h flexarm_constants.h flexarm_f.h
	$(CC) $(CFLAGS) -c flexarm_f_controller.c -o $@

# double: the generated code and the plain API; float: the same for flexarm_f_*
libflexarm.a: flexarm.o flexarm_controller.o
	ar rcs $@ $^

libflexarm_f.a: flexarm_f.o flexarm_f_controller.o
	ar rcs $@ $^

flexarm_main: main.c libflexarm.a
	$(CC) $(CFLAGS) main.c -L. -lflexarm -lm -o $@

flexarm_sil: flexarm_sil.c libflexarm.a libflexarm_f.a
	$(CC) $(CFLAGS) flexarm_sil.c -L. -lflexarm -lflexarm_f -lm -o $@

test_controller: test_controller.c libflexarm.a libflexarm_f.a
	$(CC) $(CFLAGS) test_controller.c -L. -lflexarm -lflexarm_f -lm \
	  -Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free -o $@

# The C tests: the closed-loop example stays finite; the plain API passes its checks; the SIL
# run (controller at TS, exact y and a 2^20-count encoder) reports its tracking (JSON). With
# the designed preset's p the closed-loop example ends near the reference and the SIL meets
# the tracking targets (--check-targets); another setting's targets are its own.
test: flexarm_main flexarm_sil test_controller
	./flexarm_main $(PARAMS) 20 $(TS) > run.csv || test $$? -eq 3
	./test_controller $(PARAMS)
	./flexarm_sil $(PARAMS) 20 $(TS) $(if $(findstring designed,$(PARAMS)),--check-targets)
	./flexarm_sil $(PARAMS) 20 $(TS) --resolution 5.992112452678286e-06 $(if $(findstring designed,$(PARAMS)),--check-targets)

# Every step function on NaN / inf / 1e300 states and parameters under ASan + UBSan.
sanitize: test_flexarm.c flexarm.c flexarm.h
	$(CC) $(CFLAGS) $(SANITIZE) test_flexarm.c flexarm.c -lm -o test_flexarm
	./test_flexarm $(PARAMS)

# FUZZ_CASES random and extreme inputs through the step functions under ASan + UBSan.
fuzz: fuzz_flexarm.c flexarm.c flexarm_f.c flexarm.h flexarm_constants.h
	$(CC) $(CFLAGS) $(SANITIZE) fuzz_flexarm.c flexarm.c flexarm_f.c -lm -o fuzz_flexarm
	./fuzz_flexarm $(PARAMS) $(FUZZ_CASES) $(FUZZ_SEED)

# ns per controller step and per closed-loop RHS on this machine (flexarm c-cost adds sizes).
cost: cost_flexarm.c libflexarm.a
	$(CC) $(CFLAGS) cost_flexarm.c -L. -lflexarm -lm -o cost_flexarm
	./cost_flexarm $(PARAMS) 20000

# The specialised build (`flexarm codegen --specialize`: flexarm_spec.c), when the folder has one.
ifneq ($(wildcard flexarm_spec.c),)
all: libflexarm_spec.a

flexarm_spec.o: flexarm_spec.c flexarm_spec.h
	$(CC) $(CFLAGS) -c flexarm_spec.c -o $@

flexarm_spec_controller.o: flexarm_spec_controller.c flexarm_spec_controller.h flexarm_spec.h flexarm_spec_constants.h
	$(CC) $(CFLAGS) -c flexarm_spec_controller.c -o $@

RK_CORE = flexarm_rk_core.h flexarm_rk_rollout.h flexarm_dp54_core.h flexarm_dop853_core.h flexarm_adams_core.h

flexarm_dp54.o: flexarm_dp54.c flexarm_dp54.h $(RK_CORE) flexarm_spec.h flexarm_constants.h
	$(CC) $(CFLAGS) -c flexarm_dp54.c -o $@

flexarm_dop853.o: flexarm_dop853.c flexarm_dop853.h $(RK_CORE) flexarm_spec.h flexarm_constants.h
	$(CC) $(CFLAGS) -c flexarm_dop853.c -o $@

flexarm_adams.o: flexarm_adams.c flexarm_adams.h $(RK_CORE) flexarm_spec.h flexarm_constants.h
	$(CC) $(CFLAGS) -c flexarm_adams.c -o $@

# the specialised controller, and the C fast path (flexarm_dp54.h, flexarm_dop853.h, flexarm_adams.h: adaptive rollouts of the loop)
libflexarm_spec.a: flexarm_spec.o flexarm_spec_controller.o flexarm_dp54.o flexarm_dop853.o flexarm_adams.o
	ar rcs $@ $^

all: spec_rollout

spec_rollout: spec_rollout.c libflexarm_spec.a
	$(CC) $(CFLAGS) spec_rollout.c -L. -lflexarm_spec -lm -o $@

# ns per step of the specialised controller beside the generic one (same p, same plant)
cost-spec: cost_spec.c libflexarm.a libflexarm_spec.a
	$(CC) $(CFLAGS) cost_spec.c -L. -lflexarm_spec -lflexarm -lm -o cost_spec
	./cost_spec $(PARAMS) 20000
endif

clean:
	rm -f *.o libflexarm.a libflexarm_f.a libflexarm_spec.a flexarm_main flexarm_sil test_controller test_flexarm \
	  fuzz_flexarm cost_flexarm cost_spec spec_rollout run.csv

.PHONY: all test sanitize fuzz cost cost-spec clean
