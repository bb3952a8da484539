// GNG adjacency kept on chip (the loop's edges, driven by gng_loop_seq): one row per node of DEG entries
// {valid, neighbour, age}; an edge is held in both of its
// endpoints' rows with the same age.
// UPDATE(a, b, max_age), Fritzke's edge step for winner a and second b, in the cpu GNG's (NeuPy's)
// order: (a, b) is set to age 0 (created if new), then every edge of a whose age is >= max_age is
// removed and every other one ages by one, so:
//   1. an edge of a of age g is kept iff g < max_age (or g saturated at 2**AGE_BITS - 1 under
//      max_age = 2**AGE_BITS - 1: that value means "never"), with age g + 1; (a, b) counts as g = 0, so
//      it ends at age 1, and is removed (or not created) under max_age = 0;
//   2. if (a, b) did not exist (and max_age > 0) it is created at age 1: in the lowest free entry of
//      each row (after the removals); in a full row the oldest entry (ties: the lowest) is dropped for
//      it (the degree limit, a documented departure from the float GNG), and the dropped edge leaves
//      the other endpoint's row too;
//   3. every node other than a that lost its last edge is reported (res_iso), in tsk order; under
//      max_age = 0 that includes b when its row ends empty (the float GNG removes b then too).
// The tasks after row a: one per valid entry of a's old row (the neighbour's copy updated or removed),
// the new edge in b's row (unless (a, b) existed), the edge b's full row dropped (if any): n tasks of
// the first DEG + 1 (their rows are all different), issued one a cycle, lowest first, and each read,
// compared and written in a 3-stage pipeline, then the last once the b-row task has named its node.
// An update takes ADJ_TASK_CYCLES * n + ADJ_UPDATE_OVERHEAD (+ ADJ_DROP_CYCLES when b's full row drops
// an edge) cycles from start to done: 8 to 19 at DEG 8 (n is 1 at least: a's row holds b, or b's task
// runs), where issuing all DEG + 2 whatever their entries took 19 every time.
// SPLIT(a, b, c), the edge split of an insertion (new node c between a and b, the cpu GNG's
//   _drop_edge(a, b), _add_edge(a, c, 0), _add_edge(b, c, 0)): in row a the entry of b becomes {c, 0},
//   in row b the entry of a becomes {c, 0} (in place: neither degree changes, so no entry is dropped),
//   and row c is written whole: entry 0 {a, 0}, entry 1 {b, 0}, the others empty. The caller gives an
//   existing edge (a, b) and a c without edges (a fresh or freed slot); ADJ_SPLIT_CYCLES cycles.
// READ(a): row a in res_*. CLEAR: every row empty, N_MAX + 2 cycles. Other opcodes: 2 cycles.
// Reset clears the registers, not the rows (block RAM): clear first.
`timescale 1ns / 1ps
`default_nettype none
`include "gng_spec.vh"

module gng_adjacency #(
    parameter N_MAX = `GNG_N_MAX,   // nodes: a power of two, 4..2**MARK_ENTRY_BITS
    parameter DEG = `GNG_DEG_MAX    // entries per row (the degree limit): 2..16
) (
    input  wire                         clk,
    input  wire                         rst,
    input  wire                         start,
    input  wire [2:0]                   op,
    input  wire [$clog2(N_MAX)-1:0]     node_a,
    input  wire [$clog2(N_MAX)-1:0]     node_b,
    input  wire [$clog2(N_MAX)-1:0]     node_c,      // SPLIT: the new node
    input  wire [`GNG_AGE_BITS-1:0]     max_age,
    output wire                         busy,
    output reg                          done,
    output reg  [15:0]                  cycles,
    output reg  [DEG-1:0]               res_valid,   // row a after the update (or READ)
    output reg  [DEG*$clog2(N_MAX)-1:0] res_nb,
    output reg  [DEG*`GNG_AGE_BITS-1:0] res_age,
    output reg  [DEG+1:0]               res_iso,     // per tsk: its node lost its last edge
    output reg  [(DEG+2)*$clog2(N_MAX)-1:0] res_iso_node
);
    localparam IW = $clog2(N_MAX);
    localparam AW = `GNG_AGE_BITS;
    localparam EB = 1 + IW + AW;           // entry {valid, neighbour, age}
    localparam TASKS = DEG + 2;
    localparam [AW-1:0] AGE_TOP = {AW{1'b1}};
    localparam [AW-1:0] AGE_ONE = {{(AW-1){1'b0}}, 1'b1};  // a refreshed or new (a, b)

    generate
        if (N_MAX < 4 || N_MAX > (1 << `GNG_MARK_ENTRY_BITS) || (N_MAX & (N_MAX - 1)) != 0) begin : g_bad_n_max
            GNG_ADJ_N_MAX_must_be_a_power_of_two_from_4_to_2_pow_MARK_ENTRY_BITS bad_parameter();
        end
        if (DEG < 2 || DEG > 16) begin : g_bad_deg
            GNG_ADJ_DEG_must_be_in_2_to_16 bad_parameter();
        end
    endgenerate

    localparam [3:0] S_IDLE = 4'd0, S_A1 = 4'd1, S_A2 = 4'd2, S_A3 = 4'd3, S_TASKS = 4'd4, S_W1 = 4'd5,
                     S_W2 = 4'd6, S_LAST = 4'd7, S_L1 = 4'd8, S_L2 = 4'd9, S_CLEAR = 4'd10, S_DONE = 4'd11,
                     S_READ = 4'd12, S_SA = 4'd13, S_SB = 4'd14, S_SC = 4'd15;
    localparam K_NONE = 2'd0, K_SET = 2'd1, K_REMOVE = 2'd2, K_INSERT = 2'd3;

    reg [3:0]     state;
    reg [2:0]     op_r;                    // the command's opcode, taken at start (op may change after)
    reg [IW-1:0]  a_r, b_r, c_r;
    reg [AW-1:0]  max_r;
    reg           max_top;                 // max_age == AGE_TOP: saturated edges are kept
    reg           max_zero;                // max_age == 0: (a, b) is removed, or not created
    reg [IW-1:0]  addr;
    // the task list, filled when row a is written; t_go: the tasks of the first DEG + 1 still to issue
    // (those that change a row, or check b's); the one issued is the lowest (tsk, one-hot)
    reg [DEG:0]   t_go;
    reg [1:0]     t_kind [0:TASKS-1];
    reg [IW-1:0]  t_node [0:TASKS-1];
    reg [AW-1:0]  t_age [0:TASKS-1];

    (* ram_style = "block" *) reg [DEG*EB-1:0] mem [0:N_MAX-1];
    reg [DEG*EB-1:0] q;                    // the row read; row a stays until the tasks' reads start
    // a task's row is read when it is issued: one task a cycle of the first DEG + 1 (their rows are all
    // different), the last (the edge b's full row dropped) after the b-row task has named its node
    wire          issue = (state == S_TASKS) || (state == S_LAST);
    reg [TASKS-1:0] tsk;                   // the task issued now, one-hot
    reg [IW-1:0]    tsk_node;
    reg [AW-1:0]    tsk_age;
    reg [1:0]       tsk_kind;
    reg             go_below;              // a task below i still to issue
    integer i;
    always @* begin
        tsk = {TASKS{1'b0}};
        tsk[TASKS-1] = (state == S_LAST);
        go_below = 1'b0;
        for (i = 0; i <= DEG; i = i + 1) begin
            tsk[i] = (state != S_LAST) && t_go[i] && !go_below;
            go_below = go_below | t_go[i];
        end
        tsk_node = {IW{1'b0}};
        tsk_age = {AW{1'b0}};
        tsk_kind = K_NONE;
        for (i = 0; i < TASKS; i = i + 1) begin
            if (tsk[i]) begin
                tsk_node = tsk_node | t_node[i];
                tsk_age = tsk_age | t_age[i];
                tsk_kind = tsk_kind | t_kind[i];
            end
        end
    end
    // SPLIT reads row a at start and row b in S_SA
    wire          rd = (state == S_IDLE && start) || issue || (state == S_SA);
    wire [IW-1:0] rd_addr = (state == S_IDLE) ? node_a : (state == S_SA) ? b_r : tsk_node;
    reg           we;
    reg [IW-1:0]  wr_addr;
    reg [DEG*EB-1:0] wr_data;
    always @(posedge clk) begin
        if (rd) q <= mem[rd_addr];
        if (we) mem[wr_addr] <= wr_data;
    end

    assign busy = (state != S_IDLE);

    // The row steps are cut into registered stages so that no register-to-register path exceeds the
    // timing bound (issue 10: 10 cells after synth_xilinx): stage 1 the per-entry matches, the
    // saturating age increments and the age comparisons; stage 2 the pairwise "entry j beats entry k"
    // comparisons of the oldest-entry search and the keep bits; stage 3 (combinational, into the
    // registered write) the one-hot free and oldest entries and the new row. Every entry select is
    // one-hot (an AND-OR), never an index times the entry width.
    integer j, k;

    // ---------------------------------------------------------------- row a, stage 1 (q = row a)
    reg [DEG-1:0]    s1_match, s1_lt, s1_sat;
    reg [AW-1:0]     s1_g1 [0:DEG-1];          // the entry's age after the update (1 for (a, b))
    // ---------------------------------------------------------------- row a, stage 2
    reg [DEG-1:0]    s2_keep;
    reg              s2_found;
    reg [DEG*DEG-1:0] s2_beats;                // [j*DEG + k]: entry j is older than k (ties: lower j)
    // ---------------------------------------------------------------- row a, stage 3 (combinational)
    reg [DEG-1:0]    a_free_oh, a_old_oh, a_slot_oh;
    reg              a_have_free, a_drop_any;
    reg [DEG*EB-1:0] new_a;
    reg [1:0]        a_kind [0:DEG-1];
    always @* begin
        a_have_free = ~&s2_keep;
        for (j = 0; j < DEG; j = j + 1) begin
            a_free_oh[j] = !s2_keep[j];
            a_old_oh[j] = 1'b1;
            for (k = 0; k < DEG; k = k + 1) begin
                if (k < j) a_free_oh[j] = a_free_oh[j] & s2_keep[k];
                if (k != j) a_old_oh[j] = a_old_oh[j] & s2_beats[j*DEG + k];
            end
        end
        a_drop_any = !s2_found && !max_zero && !a_have_free;
        a_slot_oh = (s2_found || max_zero) ? {DEG{1'b0}} : (a_have_free ? a_free_oh : a_old_oh);
        for (j = 0; j < DEG; j = j + 1) begin
            if (a_slot_oh[j]) new_a[j*EB +: EB] = {1'b1, b_r, AGE_ONE};
            else if (s2_keep[j]) new_a[j*EB +: EB] = {1'b1, q[j*EB + AW +: IW], s1_g1[j]};
            else new_a[j*EB +: EB] = {EB{1'b0}};
            a_kind[j] = !q[j*EB + EB-1] ? K_NONE :
                        (s2_keep[j] && !(a_drop_any && a_old_oh[j])) ? K_SET : K_REMOVE;
        end
    end

    // ---------------------------------------------------------------- a neighbour's row: one task
    // A task moves through three stages, one a cycle: issue (its row read; its kind, node and age
    // taken), p1 (q = the row: matches, free-entry priority, pairwise age comparisons), p2 (the row
    // modified and written, isolation reported).
    reg           p1_v, p2_v;
    reg [1:0]     p1_kind, p2_kind;
    reg [IW-1:0]  p1_node, p2_node, p1_other;   // other: the node whose entry the task changes
    reg [AW-1:0]  p1_age, p2_age;
    reg [TASKS-1:0] p1_tsk, p2_tsk;        // one-hot
    reg [DEG*EB-1:0] q2;                   // the row, one stage on
    reg [DEG-1:0] n_match, n_free_oh;
    reg           n_have_free;
    reg [DEG*DEG-1:0] n_beats;
    // p2 (combinational, into the registered write)
    reg [DEG-1:0] n_old_oh, n_slot_oh;
    reg [DEG*EB-1:0] new_n;
    reg           n_empty;
    reg [IW-1:0]  dropped_b;               // the edge b's full row gives up
    always @* begin
        for (j = 0; j < DEG; j = j + 1) begin
            n_old_oh[j] = 1'b1;
            for (k = 0; k < DEG; k = k + 1)
                if (k != j) n_old_oh[j] = n_old_oh[j] & n_beats[j*DEG + k];
        end
        n_slot_oh = (p2_kind != K_INSERT) ? {DEG{1'b0}} : (n_have_free ? n_free_oh : n_old_oh);
        new_n = q2;
        dropped_b = {IW{1'b0}};
        n_empty = 1'b1;
        for (j = 0; j < DEG; j = j + 1) begin
            if (n_slot_oh[j]) new_n[j*EB +: EB] = {1'b1, a_r, p2_age};
            else if (n_match[j] && p2_kind == K_SET) new_n[j*EB +: AW] = p2_age;
            else if (n_match[j] && p2_kind == K_REMOVE) new_n[j*EB + EB-1] = 1'b0;
            if (n_old_oh[j]) dropped_b = dropped_b | q2[j*EB + AW +: IW];
            if (new_n[j*EB + EB-1]) n_empty = 1'b0;
        end
    end

    // SPLIT: the row read (q) with its entry of `from` replaced by {c, 0}
    wire [IW-1:0]    rl_from = (state == S_SA) ? b_r : a_r;
    reg [DEG*EB-1:0] relinked;
    integer r;
    always @* begin
        relinked = q;
        for (r = 0; r < DEG; r = r + 1)
            if (q[r*EB + EB-1] && q[r*EB + AW +: IW] == rl_from) relinked[r*EB +: EB] = {1'b1, c_r, {AW{1'b0}}};
    end

    always @(posedge clk) begin
        // issue -> p1
        p1_v <= issue && !rst;
        p1_kind <= tsk_kind;
        p1_node <= tsk_node;
        p1_age <= tsk_age;
        p1_tsk <= tsk;
        // the last task removes b from the dropped node's row; the others change a's entry
        p1_other <= tsk[TASKS-1] ? b_r : a_r;
        // p1 -> p2 (q = the task's row)
        p2_v <= p1_v && !rst;
        p2_kind <= p1_kind;
        p2_node <= p1_node;
        p2_age <= p1_age;
        p2_tsk <= p1_tsk;
        q2 <= q;
        for (j = 0; j < DEG; j = j + 1) begin
            n_match[j] <= q[j*EB + EB-1] && q[j*EB + AW +: IW] == p1_other;
            n_free_oh[j] <= !q[j*EB + EB-1];
            for (k = 0; k < DEG; k = k + 1) begin
                if (k < j && !q[k*EB + EB-1]) n_free_oh[j] <= 1'b0;
                n_beats[j*DEG + k] <= (j < k) ? q[j*EB +: AW] >= q[k*EB +: AW] : q[j*EB +: AW] > q[k*EB +: AW];
            end
        end
        n_have_free <= 1'b0;
        for (j = 0; j < DEG; j = j + 1)
            if (!q[j*EB + EB-1]) n_have_free <= 1'b1;
    end

    // ---------------------------------------------------------------- sequencing
    integer t;
    always @(posedge clk) begin
        done <= 1'b0;
        we <= 1'b0;
        if (rst) begin
            state <= S_IDLE;
            cycles <= 16'd0;
            op_r <= 3'd0;
            a_r <= 0;
            b_r <= 0;
            c_r <= 0;
            max_r <= 0;
            max_top <= 1'b0;
            max_zero <= 1'b0;
            addr <= 0;
            t_go <= 0;
            res_valid <= 0;
            res_nb <= 0;
            res_age <= 0;
            res_iso <= 0;
            res_iso_node <= 0;
            for (t = 0; t < TASKS; t = t + 1) t_kind[t] <= K_NONE;
        end else begin
            if (busy) cycles <= cycles + 16'd1;
            if (p2_v && p2_kind != K_NONE) begin  // a task's p2: its row written
                we <= 1'b1;
                wr_addr <= p2_node;
                wr_data <= new_n;
                // constant indices: a variable part-select would put the task's index * IW into the path
                for (t = 0; t < TASKS; t = t + 1) begin
                    if (n_empty && p2_tsk[t]) begin
                        res_iso[t] <= 1'b1;
                        res_iso_node[t*IW +: IW] <= p2_node;
                    end
                end
                if (p2_kind == K_INSERT && !n_have_free) begin
                    // b's row was full: the dropped edge (b, x) leaves x's row too
                    t_kind[DEG+1] <= K_REMOVE;
                    t_node[DEG+1] <= dropped_b;
                end
            end
            case (state)
                S_IDLE: if (start) begin
                    cycles <= 16'd1;
                    op_r <= op;
                    a_r <= node_a;
                    b_r <= node_b;
                    c_r <= node_c;
                    max_r <= max_age;
                    max_top <= &max_age;
                    max_zero <= ~|max_age;
                    addr <= 0;
                    case (op)
                        `GNG_ADJ_OP_UPDATE: begin
                            res_iso <= 0;
                            res_iso_node <= 0;
                            state <= S_A1;
                        end
                        `GNG_ADJ_OP_READ: state <= S_READ;
                        `GNG_ADJ_OP_SPLIT: state <= S_SA;
                        `GNG_ADJ_OP_CLEAR: state <= S_CLEAR;
                        default: state <= S_DONE;
                    endcase
                end
                S_A1: begin  // q = row a
                    // (a, b) is taken as age 0 (set before the ageing): kept iff max_age > 0, at age 1
                    for (j = 0; j < DEG; j = j + 1) begin
                        if (q[j*EB + EB-1] && q[j*EB + AW +: IW] == b_r) begin
                            s1_match[j] <= 1'b1;
                            s1_sat[j] <= 1'b0;
                            s1_lt[j] <= !max_zero;
                            s1_g1[j] <= AGE_ONE;
                        end else begin
                            s1_match[j] <= 1'b0;
                            s1_sat[j] <= &q[j*EB +: AW];
                            s1_lt[j] <= q[j*EB +: AW] < max_r;
                            s1_g1[j] <= (&q[j*EB +: AW]) ? AGE_TOP : q[j*EB +: AW] + 1'b1;
                        end
                    end
                    state <= S_A2;
                end
                S_A2: begin
                    // kept: valid and (age < max_age, or saturated under max_age = AGE_TOP)
                    for (j = 0; j < DEG; j = j + 1) begin
                        s2_keep[j] <= q[j*EB + EB-1] && (s1_lt[j] || (s1_sat[j] && max_top));
                        for (k = 0; k < DEG; k = k + 1)
                            s2_beats[j*DEG + k] <= (j < k) ? s1_g1[j] >= s1_g1[k] : s1_g1[j] > s1_g1[k];
                    end
                    s2_found <= |s1_match;
                    state <= S_A3;
                end
                S_A3: begin  // write row a's new value, list the tasks
                    we <= 1'b1;
                    wr_addr <= a_r;
                    wr_data <= new_a;
                    for (t = 0; t < DEG; t = t + 1) begin
                        t_node[t] <= q[t*EB + AW +: IW];
                        t_age[t] <= s1_g1[t];
                        t_kind[t] <= a_kind[t];
                        t_go[t] <= q[t*EB + EB-1];  // a_kind is K_NONE just for an empty entry
                    end
                    // a new (a, b) in b's row; under max_age = 0 nothing is added, but b is checked
                    // for isolation (a remove that matches no entry)
                    t_node[DEG] <= b_r;
                    t_age[DEG] <= AGE_ONE;
                    t_kind[DEG] <= s2_found ? K_NONE : (max_zero ? K_REMOVE : K_INSERT);
                    t_go[DEG] <= !s2_found;
                    t_age[DEG+1] <= {AW{1'b0}};  // (its kind and node: from the b-row task, S_W2)
                    for (t = 0; t < DEG; t = t + 1) begin
                        res_valid[t] <= new_a[t*EB + EB-1];
                        res_nb[t*IW +: IW] <= new_a[t*EB + AW +: IW];
                        res_age[t*AW +: AW] <= new_a[t*EB +: AW];
                    end
                    state <= S_TASKS;
                end
                S_TASKS: begin  // task tsk issued (t_go is never empty here: see the module's comment)
                    t_go <= t_go & ~tsk[DEG:0];
                    if ((t_go & ~tsk[DEG:0]) == 0) state <= S_W1;
                end
                S_W1: state <= S_W2;      // the last task issued in p1
                // ... in p2: written next cycle, done with it; or the b-row task whose full row drops an
                // edge (its node named now): the last task follows
                S_W2: state <= (p2_kind == K_INSERT && !n_have_free) ? S_LAST : S_DONE;
                S_LAST: state <= S_L1;    // the last task issued
                S_L1: state <= S_L2;
                S_L2: state <= S_DONE;    // the last task written
                S_READ: state <= S_DONE;  // (the row was read at start; latched in S_DONE)
                S_SA, S_SB: begin  // q = row a, then row b: the entry of the other one relinked to c
                    we <= 1'b1;
                    wr_addr <= (state == S_SA) ? a_r : b_r;
                    wr_data <= relinked;
                    state <= (state == S_SA) ? S_SB : S_SC;
                end
                S_SC: begin        // row c: {a, 0}, {b, 0}
                    we <= 1'b1;
                    wr_addr <= c_r;
                    wr_data <= {{(DEG-2)*EB{1'b0}}, 1'b1, b_r, {AW{1'b0}}, 1'b1, a_r, {AW{1'b0}}};
                    state <= S_DONE;
                end
                S_CLEAR: begin
                    we <= 1'b1;
                    wr_addr <= addr;
                    wr_data <= {DEG*EB{1'b0}};
                    addr <= addr + 1'b1;
                    if (addr == {IW{1'b1}}) state <= S_DONE;
                end
                default: begin  // S_DONE
                    if (op_r == `GNG_ADJ_OP_READ) begin
                        for (t = 0; t < DEG; t = t + 1) begin
                            res_valid[t] <= q[t*EB + EB-1];
                            res_nb[t*IW +: IW] <= q[t*EB + AW +: IW];
                            res_age[t*AW +: AW] <= q[t*EB +: AW];
                        end
                    end
                    done <= 1'b1;
                    state <= S_IDLE;
                end
            endcase
        end
    end
endmodule
