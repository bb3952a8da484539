// GNG adjacency kept on chip (a piece of the streaming whole loop of issue 10, not yet wired into
// gng_accel): one row per node of DEG entries {valid, neighbour, age}; an edge is held in both of its
// endpoints' rows with the same age.
// UPDATE(a, b, max_age), Fritzke's edge step for winner a and second b:
//   1. every edge of a ages by one (saturating at 2**AGE_BITS - 1); the edge (a, b) gets age 0;
//   2. edges of a older than max_age are removed;
//   3. if (a, b) did not exist it is created: in the lowest free entry of each row; in a full row the
//      oldest entry (ties: the lowest) is dropped for it (the degree limit, a documented departure from
//      the float GNG), and the dropped edge leaves the other endpoint's row too;
//   4. every node that lost its last edge is reported (res_iso), in tsk order.
// The tasks after row a: one per entry of a's old row (the neighbour's copy updated or removed), the
// new edge in b's row, the edge b's row dropped (if any): DEG + 2 tasks of ADJ_TASK_CYCLES each, so an
// update takes a constant 2 * (DEG + 2) + ADJ_UPDATE_OVERHEAD cycles from start to done.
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
    input  wire [1:0]                   op,
    input  wire [$clog2(N_MAX)-1:0]     node_a,
    input  wire [$clog2(N_MAX)-1:0]     node_b,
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
    localparam TW = $clog2(TASKS + 1);
    localparam [AW-1:0] AGE_TOP = {AW{1'b1}};

    generate
        if (N_MAX < 4 || N_MAX > (1 << `GNG_MARK_ENTRY_BITS) || (N_MAX & (N_MAX - 1)) != 0) begin : g_bad_n_max
            GNG_ADJ_N_MAX_must_be_a_power_of_two_from_4_to_2_pow_MARK_ENTRY_BITS bad_parameter();
        end
        if (DEG < 2 || DEG > 16) begin : g_bad_deg
            GNG_ADJ_DEG_must_be_in_2_to_16 bad_parameter();
        end
    endgenerate

    localparam S_IDLE = 3'd0, S_ROWA = 3'd1, S_TREAD = 3'd2, S_TMOD = 3'd3, S_CLEAR = 3'd4, S_DONE = 3'd5,
               S_READ = 3'd6;
    localparam K_NONE = 2'd0, K_SET = 2'd1, K_REMOVE = 2'd2, K_INSERT = 2'd3;

    reg [2:0]     state;
    reg [IW-1:0]  a_r, b_r;
    reg [AW-1:0]  max_r;
    reg [IW-1:0]  addr;
    reg [TW-1:0]  tsk;
    // the tsk list, filled when row a is written
    reg [1:0]     t_kind [0:TASKS-1];
    reg [IW-1:0]  t_node [0:TASKS-1];
    reg [AW-1:0]  t_age [0:TASKS-1];

    (* ram_style = "block" *) reg [DEG*EB-1:0] mem [0:N_MAX-1];
    reg [DEG*EB-1:0] q;
    wire          rd = (state == S_IDLE && start) || (state == S_TREAD);
    wire [IW-1:0] rd_addr = (state == S_IDLE) ? node_a : t_node[tsk];
    reg           we;
    reg [IW-1:0]  wr_addr;
    reg [DEG*EB-1:0] wr_data;
    always @(posedge clk) begin
        if (rd) q <= mem[rd_addr];
        if (we) mem[wr_addr] <= wr_data;
    end

    assign busy = (state != S_IDLE);

    // ---------------------------------------------------------------- row a: age, refresh, prune, insert
    reg [DEG*EB-1:0] new_a;
    reg [DEG-1:0]    keep;
    reg [AW-1:0]     g1 [0:DEG-1];
    reg              found, have_free, drop_any;
    integer          free_j, old_j;
    reg [AW-1:0]     old_age;
    integer j;
    always @* begin
        found = 1'b0;
        for (j = 0; j < DEG; j = j + 1) begin
            if (q[j*EB + EB-1] && q[j*EB + AW +: IW] == b_r) begin
                g1[j] = {AW{1'b0}};
                found = 1'b1;
            end else begin
                g1[j] = (q[j*EB +: AW] == AGE_TOP) ? AGE_TOP : q[j*EB +: AW] + 1'b1;
            end
            keep[j] = q[j*EB + EB-1] && (g1[j] <= max_r);
        end
        have_free = 1'b0;
        free_j = 0;
        for (j = DEG - 1; j >= 0; j = j - 1) begin
            if (!keep[j]) begin
                have_free = 1'b1;
                free_j = j;
            end
        end
        old_j = 0;
        old_age = g1[0];
        for (j = 1; j < DEG; j = j + 1) begin
            if (g1[j] > old_age) begin
                old_j = j;
                old_age = g1[j];
            end
        end
        drop_any = !found && !have_free;
        new_a = {DEG*EB{1'b0}};
        for (j = 0; j < DEG; j = j + 1) begin
            if (keep[j]) new_a[j*EB +: EB] = {1'b1, q[j*EB + AW +: IW], g1[j]};
        end
        if (!found) new_a[(have_free ? free_j : old_j)*EB +: EB] = {1'b1, b_r, {AW{1'b0}}};
    end

    // ---------------------------------------------------------------- a neighbour's row: one tsk
    wire [1:0]    kind = t_kind[tsk];
    // the node whose entry a task changes: a, except in the last task (b's dropped edge leaves x's row)
    wire [IW-1:0] other = (tsk == TASKS - 1) ? b_r : a_r;
    reg [DEG*EB-1:0] new_n;
    reg           t_free, n_empty;
    integer       t_free_j, t_old_j;
    reg [AW-1:0]  t_old_age;
    integer i;
    always @* begin
        new_n = q;
        for (i = 0; i < DEG; i = i + 1) begin
            if (q[i*EB + EB-1] && q[i*EB + AW +: IW] == other && kind != K_INSERT) begin
                if (kind == K_SET) new_n[i*EB +: AW] = t_age[tsk];
                else new_n[i*EB + EB-1] = 1'b0;
            end
        end
        t_free = 1'b0;
        t_free_j = 0;
        for (i = DEG - 1; i >= 0; i = i - 1) begin
            if (!q[i*EB + EB-1]) begin
                t_free = 1'b1;
                t_free_j = i;
            end
        end
        t_old_j = 0;
        t_old_age = q[AW-1:0];
        for (i = 1; i < DEG; i = i + 1) begin
            if (q[i*EB +: AW] > t_old_age) begin
                t_old_j = i;
                t_old_age = q[i*EB +: AW];
            end
        end
        if (kind == K_INSERT) new_n[(t_free ? t_free_j : t_old_j)*EB +: EB] = {1'b1, a_r, {AW{1'b0}}};
        n_empty = 1'b1;
        for (i = 0; i < DEG; i = i + 1) begin
            if (new_n[i*EB + EB-1]) n_empty = 1'b0;
        end
    end
    wire [IW-1:0] dropped_b = q[t_old_j*EB + AW +: IW];  // the edge b's full row gives up

    // ---------------------------------------------------------------- sequencing
    integer t;
    always @(posedge clk) begin
        done <= 1'b0;
        we <= 1'b0;
        if (rst) begin
            state <= S_IDLE;
            cycles <= 16'd0;
            a_r <= 0;
            b_r <= 0;
            max_r <= 0;
            addr <= 0;
            tsk <= 0;
            res_valid <= 0;
            res_nb <= 0;
            res_age <= 0;
            res_iso <= 0;
            res_iso_node <= 0;
            for (t = 0; t < TASKS; t = t + 1) t_kind[t] <= K_NONE;
        end else begin
            if (busy) cycles <= cycles + 16'd1;
            case (state)
                S_IDLE: if (start) begin
                    cycles <= 16'd1;
                    a_r <= node_a;
                    b_r <= node_b;
                    max_r <= max_age;
                    addr <= 0;
                    tsk <= 0;
                    case (op)
                        `GNG_ADJ_OP_UPDATE: begin
                            res_iso <= 0;
                            res_iso_node <= 0;
                            state <= S_ROWA;
                        end
                        `GNG_ADJ_OP_READ: state <= S_READ;
                        `GNG_ADJ_OP_CLEAR: state <= S_CLEAR;
                        default: state <= S_DONE;
                    endcase
                end
                S_ROWA: begin  // q = row a: write its new value, list the tasks
                    we <= 1'b1;
                    wr_addr <= a_r;
                    wr_data <= new_a;
                    for (t = 0; t < DEG; t = t + 1) begin
                        t_node[t] <= q[t*EB + AW +: IW];
                        t_age[t] <= g1[t];
                        t_kind[t] <= !q[t*EB + EB-1] ? K_NONE :
                                     (keep[t] && !(drop_any && old_j == t)) ? K_SET : K_REMOVE;
                    end
                    t_node[DEG] <= b_r;
                    t_age[DEG] <= {AW{1'b0}};
                    t_kind[DEG] <= found ? K_NONE : K_INSERT;
                    t_kind[DEG+1] <= K_NONE;
                    for (t = 0; t < DEG; t = t + 1) begin
                        res_valid[t] <= new_a[t*EB + EB-1];
                        res_nb[t*IW +: IW] <= new_a[t*EB + AW +: IW];
                        res_age[t*AW +: AW] <= new_a[t*EB +: AW];
                    end
                    state <= S_TREAD;
                end
                S_TREAD: state <= S_TMOD;  // the tsk's row is read in this cycle
                S_TMOD: begin
                    if (kind != K_NONE) begin
                        we <= 1'b1;
                        wr_addr <= t_node[tsk];
                        wr_data <= new_n;
                        if (n_empty) begin
                            res_iso[tsk] <= 1'b1;
                            res_iso_node[tsk*IW +: IW] <= t_node[tsk];
                        end
                        if (kind == K_INSERT && !t_free) begin
                            // b's row was full: the dropped edge (b, x) leaves x's row too
                            t_kind[DEG+1] <= K_REMOVE;
                            t_node[DEG+1] <= dropped_b;
                        end
                    end
                    if (tsk == TASKS - 1) state <= S_DONE;
                    else begin
                        tsk <= tsk + 1'b1;
                        state <= S_TREAD;
                    end
                end
                S_READ: state <= S_DONE;  // (the row was read at start; latched in S_DONE)
                S_CLEAR: begin
                    we <= 1'b1;
                    wr_addr <= addr;
                    wr_data <= {DEG*EB{1'b0}};
                    addr <= addr + 1'b1;
                    if (addr == {IW{1'b1}}) state <= S_DONE;
                end
                default: begin  // S_DONE
                    if (op == `GNG_ADJ_OP_READ) begin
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
